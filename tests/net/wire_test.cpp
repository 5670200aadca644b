// The bootstrap bodies of wire.h: address entries and the peer table rank 0 sends to everyone.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "net/wire.h"

namespace vmdsm::net {
namespace {

TEST(PeerTable, RoundTripsEveryField) {
    std::vector<PeerEntry> in = {{"node-a", 4000, 1}, {"10.0.0.2", 65535, 16}, {"h", 1, 0}};
    auto body = encodePeerTable(in);
    // u32 count, then per entry u16 port, u8 channels, u8 host length and the host.
    ASSERT_EQ(body.size(), 4 + (4 + 6) + (4 + 8) + (4 + 1));
    EXPECT_EQ(body[0], std::byte(3));
    EXPECT_EQ(body[4], std::byte(4000 & 0xff));
    EXPECT_EQ(body[5], std::byte(4000 >> 8));
    auto out = decodePeerTable(body, 3);
    ASSERT_TRUE(out) << out.message();
    ASSERT_EQ(out->size(), 3u);
    for (size_t i = 0; i < 3; ++i) {
        EXPECT_EQ((*out)[i].host, in[i].host);
        EXPECT_EQ((*out)[i].port, in[i].port);
        EXPECT_EQ((*out)[i].channels, in[i].channels);
    }
}

TEST(PeerTable, RefusesWrongCountsTruncationAndEmptyEntries) {
    std::vector<PeerEntry> in = {{"node-a", 4000, 1}, {"node-b", 4001, 1}};
    auto body = encodePeerTable(in);
    auto wrongCount = decodePeerTable(body, 3);
    ASSERT_FALSE(wrongCount);
    EXPECT_EQ(wrongCount.message(), "peer table lists 2 ranks, expected 3");
    EXPECT_FALSE(decodePeerTable(std::span(body).first(3), 2));
    for (size_t cut = 4; cut < body.size(); ++cut) {
        auto r = decodePeerTable(std::span(body).first(cut), 2);
        ASSERT_FALSE(r) << "cut at " << cut;
        EXPECT_NE(r.message().find("peer table entry"), std::string::npos) << r.message();
    }
    auto empty = encodePeerTable(std::vector<PeerEntry>{{"", 4000, 0}});
    EXPECT_FALSE(decodePeerTable(empty, 1));
    auto noPort = encodePeerTable(std::vector<PeerEntry>{{"host", 0, 0}});
    EXPECT_FALSE(decodePeerTable(noPort, 1));
}

TEST(PeerEntry, ReadAdvancesAndLongHostsAreCut) {
    std::vector<std::byte> out;
    appendPeerEntry(out, {std::string(300, 'x'), 7, 2});
    appendPeerEntry(out, {"next", 8, 0});
    ASSERT_EQ(out.size(), (4 + 255) + (4 + 4));
    std::span<const std::byte> in(out);
    auto a = readPeerEntry(in);
    ASSERT_TRUE(a);
    EXPECT_EQ(a->host, std::string(255, 'x'));
    auto b = readPeerEntry(in);
    ASSERT_TRUE(b);
    EXPECT_EQ(b->host, "next");
    EXPECT_TRUE(in.empty());
    EXPECT_FALSE(readPeerEntry(in));
}

}  // namespace
}  // namespace vmdsm::net
