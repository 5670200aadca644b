#include "net/wire.h"

#include <algorithm>
#include <cstdio>

namespace vmdsm::net {

namespace {

void put16(std::byte* p, uint16_t v) {
    p[0] = std::byte(v);
    p[1] = std::byte(v >> 8);
}
void put32(std::byte* p, uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = std::byte(v >> (8 * i));
}
void put64(std::byte* p, uint64_t v) {
    for (int i = 0; i < 8; ++i) p[i] = std::byte(v >> (8 * i));
}
uint16_t get16(const std::byte* p) { return uint16_t(uint16_t(p[0]) | uint16_t(p[1]) << 8); }
uint32_t get32(const std::byte* p) {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(p[i]) << (8 * i);
    return v;
}
uint64_t get64(const std::byte* p) {
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t(p[i]) << (8 * i);
    return v;
}

}  // namespace

void encodeHeader(const MessageHeader& h, std::byte* out) {
    put32(out, h.length);
    put16(out + 4, h.type);
    out[6] = std::byte(h.flags);
    out[7] = std::byte(h.version);
    put64(out + 8, h.requestId);
}

MessageHeader decodeHeader(const std::byte* in) {
    MessageHeader h;
    h.length = get32(in);
    h.type = get16(in + 4);
    h.flags = uint8_t(in[6]);
    h.version = uint8_t(in[7]);
    h.requestId = get64(in + 8);
    return h;
}

FrameErrorText describe(FrameError e, const MessageHeader& h) {
    FrameErrorText t{};
    switch (e) {
        case FrameError::kNone:
            std::snprintf(t.text, sizeof t.text, "no error");
            break;
        case FrameError::kBadVersion:
            std::snprintf(t.text, sizeof t.text, "wire version %u, expected %u (not a vmdsm peer?)",
                          unsigned(h.version), unsigned(kWireVersion));
            break;
        case FrameError::kUnknownType:
            std::snprintf(t.text, sizeof t.text, "message type %u is not allowed here",
                          unsigned(h.type));
            break;
        case FrameError::kTooLong:
            std::snprintf(t.text, sizeof t.text, "message type %u with a %lu-byte body exceeds its bound",
                          unsigned(h.type), static_cast<unsigned long>(h.length));
            break;
        case FrameError::kBadFlags:
            std::snprintf(t.text, sizeof t.text, "message type %u has invalid flags 0x%02x",
                          unsigned(h.type), unsigned(h.flags));
            break;
        case FrameError::kReplyWithoutId:
            std::snprintf(t.text, sizeof t.text, "reply of type %u carries request id 0",
                          unsigned(h.type));
            break;
    }
    return t;
}

bool TypeTable::add(MessageType type, std::string_view name, uint32_t maxBody) {
    if (type > kMaxMessageType || infos_[type].registered || maxBody > kMaxBodyLimit ||
        slotTypes_.size() >= kMaxSlots)
        return false;
    TypeInfo& t = infos_[type];
    t.registered = true;
    t.maxBody = maxBody;
    t.slot = uint16_t(slotTypes_.size());
    t.name = std::string(name);
    slotTypes_.push_back(type);
    return true;
}

FrameError validateHeader(const MessageHeader& h, const TypeTable& table) {
    if (h.version != kWireVersion) return FrameError::kBadVersion;
    const TypeInfo* t = table.find(h.type);
    if (!t) return FrameError::kUnknownType;
    if (h.length > t->maxBody) return FrameError::kTooLong;
    if ((h.flags & ~kKnownFlags) != 0) return FrameError::kBadFlags;
    if (h.isError() && !h.isReply()) return FrameError::kBadFlags;
    if (h.isReply() && h.requestId == 0) return FrameError::kReplyWithoutId;
    return FrameError::kNone;
}

void appendPeerEntry(std::vector<std::byte>& out, const PeerEntry& e) {
    out.push_back(std::byte(e.port));
    out.push_back(std::byte(e.port >> 8));
    out.push_back(std::byte(e.channels));
    size_t n = std::min<size_t>(e.host.size(), 255);
    out.push_back(std::byte(n));
    for (size_t i = 0; i < n; ++i) out.push_back(std::byte(e.host[i]));
}

Result<PeerEntry> readPeerEntry(std::span<const std::byte>& in) {
    if (in.size() < 4) return fail("truncated address entry");
    PeerEntry e;
    e.port = get16(in.data());
    e.channels = uint8_t(in[2]);
    size_t n = size_t(in[3]);
    if (in.size() < 4 + n) return fail("truncated host name in address entry");
    e.host.assign(reinterpret_cast<const char*>(in.data() + 4), n);
    in = in.subspan(4 + n);
    if (e.host.empty() || e.port == 0) return fail("empty address entry");
    return e;
}

std::vector<std::byte> encodePeerTable(std::span<const PeerEntry> entries) {
    std::vector<std::byte> out(4);
    put32(out.data(), uint32_t(entries.size()));
    for (const auto& e : entries) appendPeerEntry(out, e);
    return out;
}

Result<std::vector<PeerEntry>> decodePeerTable(std::span<const std::byte> in, int ranks) {
    if (in.size() < 4) return fail("peer table truncated");
    uint32_t n = get32(in.data());
    if (n != uint32_t(ranks)) return fail("peer table lists ", n, " ranks, expected ", ranks);
    in = in.subspan(4);
    std::vector<PeerEntry> entries(static_cast<size_t>(ranks));
    for (int p = 0; p < ranks; ++p) {
        auto e = readPeerEntry(in);
        if (!e) return fail("peer table entry ", p, ": ", e.message());
        entries[size_t(p)] = std::move(*e);
    }
    return entries;
}

}  // namespace vmdsm::net
