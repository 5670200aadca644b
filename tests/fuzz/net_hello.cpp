// Harness: what a peer claims while the cluster joins (net/auth.h decodeHello, net/hello_check.h,
// and the Register and PeerTable bodies of net/wire.h).
//
// Input: byte 0 chooses the cluster size (1..16) and this rank; then one byte per rank of what
// has arrived from it so far (mesh accepted, channel count or unknown, channel indices taken);
// then a Hello body (56 bytes when the input has them), which is decoded and, if it decodes,
// checked; the rest is read as Register entries (each checked) and as a whole peer table. Every
// refusal is an error value; nothing may crash, overrun or leak.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <vector>

#include "net/auth.h"
#include "net/hello_check.h"
#include "net/wire.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace vmdsm::net;
    if (size < 1) return 0;
    const int ranks = 1 + data[0] % 16;
    const int rank = (data[0] / 16) % ranks;
    std::span<const std::byte> in(reinterpret_cast<const std::byte*>(data + 1), size - 1);

    std::vector<PeerJoinState> peers(static_cast<size_t>(ranks));
    for (PeerJoinState& p : peers) {
        if (in.empty()) break;
        const uint8_t b = uint8_t(in[0]);
        in = in.subspan(1);
        p.mesh = b & 0x20;
        p.channels = (b & 0x1f) == 0x1f ? -1 : (b & 0x1f);
        if (b & 0x40) p.channelIndices.push_back(0);
        if (b & 0x80) p.channelIndices.push_back(1);
    }

    const size_t helloBytes = std::min(kHelloBytes, in.size());
    auto hello = decodeHello(in.first(helloBytes));
    in = in.subspan(helloBytes);
    if (hello) {
        const vmdsm::Status s = checkHello(*hello, rank, ranks, peers);
        if (s && hello->purpose == ConnectionPurpose::kChannel) {
            // Held channels (a rank other than 0 before the peer table) are checked again later.
            const vmdsm::Status held = checkHeldChannel(hello->fromRank, hello->channelIndex,
                                                 peers[size_t(hello->fromRank)]);
            if (!held) std::abort();  // checkHello applied it where it could
        }
    }

    std::span<const std::byte> entries = in;
    for (int from = 1; !entries.empty() && from < 64; ++from) {
        auto e = readPeerEntry(entries);
        if (!e) break;
        (void)checkRegistration(*e, from);
    }
    auto table = decodePeerTable(in, ranks);
    if (table && table->size() != size_t(ranks)) std::abort();
    return 0;
}
