// Harness: the net frame decoder (net/frame_decoder.h) on a hostile byte stream.
//
// Input: byte 0 chooses the staging size (64..2104 bytes), byte 1 the receive chunk size
// (1..256) and whether decoding starts with the handshake's type table (as every connection
// does) or the user table; the rest is the stream. A sink that accepts a handshake message
// switches to the user table, as the Communicator does. Replies with an odd request id go to
// external memory, other replies are discarded. Every delivered frame must respect its type's
// bound and be whole; nothing may crash, overrun or leak.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "net/auth.h"
#include "net/frame_decoder.h"

namespace {

using namespace vmdsm::net;

const TypeTable& userTypes() {
    static const TypeTable table = [] {
        TypeTable t;
        t.add(wire_type::kBye, "bye", 0);
        t.add(wire_type::kErrorReply, "error", wire_type::kMaxErrorReplyBytes);
        t.add(16, "small", 64);
        t.add(17, "medium", 3000);
        t.add(18, "large", 40000);
        t.add(19, "empty", 0);
        return t;
    }();
    return table;
}

struct Sink : FrameSink {
    FrameDecoder* decoder = nullptr;
    const TypeTable* table = nullptr;
    std::vector<std::byte> external;

    BodyTarget onHeader(const MessageHeader& h) override {
        if (h.isReply() && (h.requestId & 1)) {
            external.assign(h.length, std::byte{0});
            return {BodyTarget::kExternal, external.data()};
        }
        if (h.isReply()) return {BodyTarget::kDiscard};
        return {BodyTarget::kStaged};
    }
    bool onMessage(const MessageHeader& h, std::span<const std::byte> body) override {
        const TypeInfo* info = table->find(h.type);
        if (!info || h.length > info->maxBody) std::abort();
        if (!body.empty() && body.size() != h.length) std::abort();
        if (h.type == wire_type::kBye) return false;
        if (table == &handshakeTypes()) {  // the handshake is over: the user table from now on
            table = &userTypes();
            decoder->setTable(table);
        }
        return true;
    }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size < 2) return 0;
    const size_t staging = 64 + size_t(data[0]) * 8;
    const size_t chunk = 1 + size_t(data[1] & 0x7f) * 2;
    const TypeTable* table = (data[1] & 0x80) ? &userTypes() : &handshakeTypes();
    data += 2;
    size -= 2;
    FrameDecoder d(table, staging);
    Sink sink;
    sink.decoder = &d;
    sink.table = table;
    size_t off = 0;
    int discards = 0;
    while (off < size) {
        auto buf = d.recvBuffer();
        if (buf.empty()) std::abort();  // never empty while the decoder is usable
        const size_t n = std::min({buf.size(), chunk, size - off});
        std::memcpy(buf.data(), data + off, n);
        off += n;
        if (d.received(n, sink) != FrameDecoder::Outcome::kOk) break;
        // Now and then the owner of an external body gives up on it (a cancelled request).
        if (d.inExternalBody() && (off & 7) == 3 && discards++ < 4) d.discardCurrentBody();
    }
    return 0;
}
