// The wire format of vmdsm's message layer (docs/design.md, "Net"; the paper §3, Figure 3).
//
// A frame is a 16-byte header followed by `length` body bytes. All integers are little-endian.
//
//   offset  size  field
//        0     4  length     body bytes (not counting the header)
//        4     2  type       message type; 0..15 are the layer's own, 16..kMaxMessageType user
//        6     1  flags      kFlagReply | kFlagError; other bits must be zero
//        7     1  version    kWireVersion
//        8     8  requestId  0 for one-way messages; a request's id, echoed by its reply
//
// The paper's layer had a 4-byte header naming a handler; ours adds the length (so every body is
// bounded before it is read), a version byte (so a stray or old client is refused at once) and
// a request id (so replies pair with requests without parsing bodies, and a reply's body can be
// received straight into the requester's buffer).
//
// TypeTable holds, per type, its name and its largest allowed body. validateHeader() is the one
// place that decides whether a header may be acted on; nothing is allocated or dispatched for a
// header it rejects. The bootstrap bodies (an address entry, the peer table) are encoded and
// decoded here too. All functions here are pure and thread-safe; a TypeTable is immutable
// while it is shared (the Communicator fills it before its loop starts).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.h"

namespace vmdsm::net {

using MessageType = uint16_t;

inline constexpr size_t kHeaderBytes = 16;
inline constexpr uint8_t kWireVersion = 1;
inline constexpr uint8_t kFlagReply = 1;  // this frame answers requestId
inline constexpr uint8_t kFlagError = 2;  // reply only: the body is a UTF-8 reason, not a result
inline constexpr uint8_t kKnownFlags = kFlagReply | kFlagError;

// Types below kFirstUserType belong to the layer (handshake, bootstrap, bye, barrier).
inline constexpr MessageType kFirstUserType = 16;
// Highest type a user may register; keeps the type table a small flat array.
inline constexpr MessageType kMaxMessageType = 1023;
// No registered bound may exceed this (1 GiB), whatever a caller asks for.
inline constexpr uint32_t kMaxBodyLimit = 1u << 30;

// The layer's own message types. Bodies: Hello/Challenge/Proof/Welcome as in auth.h; Register
// = one address entry; PeerTable = u32 rank count, then one entry per rank, where an entry is
// u16 listening port, u8 direct channels that rank opens per peer, u8 host length, host bytes;
// Bye = empty; BarrierArrive/Release = u64 epoch; ErrorReply = the reason's text.
namespace wire_type {
inline constexpr MessageType kHello = 1;           // connector -> acceptor, opens the handshake
inline constexpr MessageType kChallenge = 2;       // acceptor -> connector: nonce and its proof
inline constexpr MessageType kProof = 3;           // connector -> acceptor: connector's proof
inline constexpr MessageType kWelcome = 4;         // acceptor -> connector: accepted
inline constexpr MessageType kRegister = 5;        // rank r -> rank 0: my listening address
inline constexpr MessageType kPeerTable = 6;       // rank 0 -> rank r: everybody's addresses
inline constexpr MessageType kBye = 7;             // orderly shutdown of a connection
inline constexpr MessageType kBarrierArrive = 8;   // rank r -> rank 0
inline constexpr MessageType kBarrierRelease = 9;  // rank 0 -> rank r
inline constexpr MessageType kErrorReply = 10;     // flags reply|error: body = a reason (text)
inline constexpr uint32_t kMaxErrorReplyBytes = 1024;
}  // namespace wire_type

struct MessageHeader {
    uint32_t length = 0;
    MessageType type = 0;
    uint8_t flags = 0;
    uint8_t version = kWireVersion;
    uint64_t requestId = 0;

    bool isReply() const { return (flags & kFlagReply) != 0; }
    bool isError() const { return (flags & kFlagError) != 0; }
};

void encodeHeader(const MessageHeader& h, std::byte* out);  // writes kHeaderBytes
MessageHeader decodeHeader(const std::byte* in);            // reads kHeaderBytes, no checks

// Why a header was refused. describe() formats a reason into a fixed-size buffer (no
// allocation) so that a hostile stream cannot make the logger allocate either.
enum class FrameError : uint8_t {
    kNone = 0,
    kBadVersion,      // version byte is not kWireVersion
    kUnknownType,     // type not registered (or not allowed in this phase)
    kTooLong,         // length above the type's registered bound
    kBadFlags,        // unknown flag bits, or error flag without reply flag
    kReplyWithoutId,  // a reply must carry a non-zero request id
};

struct FrameErrorText {
    char text[160];
};
FrameErrorText describe(FrameError e, const MessageHeader& h);

// Per-type registration: name (for logs and statistics), largest body, a dense slot index
// (0..kMaxSlots-1) used by statistics arrays.
struct TypeInfo {
    bool registered = false;
    uint32_t maxBody = 0;
    uint16_t slot = 0;
    std::string name;
};

class TypeTable {
public:
    static constexpr size_t kMaxSlots = 128;

    // Returns false if the type is out of range, already registered, maxBody above
    // kMaxBodyLimit, or all slots are used.
    bool add(MessageType type, std::string_view name, uint32_t maxBody);
    const TypeInfo* find(MessageType type) const {
        return type < infos_.size() && infos_[type].registered ? &infos_[type] : nullptr;
    }
    size_t slotCount() const { return slotTypes_.size(); }
    MessageType typeOfSlot(size_t slot) const { return slotTypes_[slot]; }

private:
    std::vector<TypeInfo> infos_ = std::vector<TypeInfo>(size_t(kMaxMessageType) + 1);
    std::vector<MessageType> slotTypes_;
};

// The single check applied to every received header before anything else happens.
FrameError validateHeader(const MessageHeader& h, const TypeTable& table);

// ---- bootstrap bodies (join: Register and PeerTable) ----

// One rank's entry: its listening address and how many direct channels it opens per peer.
struct PeerEntry {
    std::string host;  // at most 255 bytes go on the wire
    uint16_t port = 0;
    uint8_t channels = 0;
};
inline constexpr size_t kMaxPeerEntryBytes = 4 + 255;

// u16 port, u8 channels, u8 host length, host bytes (a longer host is cut at 255 bytes).
void appendPeerEntry(std::vector<std::byte>& out, const PeerEntry& e);
// Reads one entry from the front of `in` and advances it; fails on a truncated or empty entry.
Result<PeerEntry> readPeerEntry(std::span<const std::byte>& in);

// u32 rank count, then one entry per rank.
std::vector<std::byte> encodePeerTable(std::span<const PeerEntry> entries);
// Fails unless the table lists exactly `ranks` valid entries.
Result<std::vector<PeerEntry>> decodePeerTable(std::span<const std::byte> body, int ranks);

}  // namespace vmdsm::net
