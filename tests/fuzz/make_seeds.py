#!/usr/bin/env python3
"""Writes the seed inputs of the net and viewer harnesses (corpus/net_*, corpus/viewer_*), byte
for byte as the wire format (src/net/wire.h, src/net/auth.h), HTTP/1.1 and the WebSocket framing
(RFC 6455, masked client frames) lay them out. Run from anywhere; it rewrites those files."""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
HELLO, CHALLENGE, PROOF, WELCOME, REGISTER, PEER_TABLE, BYE = 1, 2, 3, 4, 5, 6, 7
ERROR_REPLY = 10
REPLY, ERROR = 1, 2


def frame(type_, body=b"", flags=0, request_id=0, version=1):
    return struct.pack("<IHBBQ", len(body), type_, flags, version, request_id) + body


def hello(size, from_rank, to_rank, purpose=1, channel=0):
    return (b"VMDSMNET" + struct.pack("<Iii", size, from_rank, to_rank) +
            bytes([purpose, channel, 0, 0]) + bytes(range(32)))


def entry(host, port, channels):
    h = host.encode()
    return struct.pack("<HBB", port, channels, len(h)) + h


def write(harness, name, data):
    d = os.path.join(HERE, "corpus", harness)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


# net_frame: [staging][chunk | 0x80 for the user table] then the stream.
hs = frame(HELLO, hello(4, 2, 0)) + frame(PROOF, bytes(32))
user = (frame(16, b"0123456789") + frame(17, bytes(300), REPLY, 7) +
        frame(18, bytes(5000), REPLY, 8) + frame(ERROR_REPLY, b"no such brick", REPLY | ERROR, 9) +
        frame(19) + frame(BYE))
write("net_frame", "handshake_then_user", bytes([0, 15]) + hs + user)
write("net_frame", "user_small_chunks", bytes([8, 0x80 | 3]) + user)
write("net_frame", "user_large_staging", bytes([255, 0x80 | 127]) + user)
write("net_frame", "bad_version", bytes([4, 0x80 | 20]) + frame(16, b"ok") + frame(16, b"x", version=2))
write("net_frame", "reply_without_id", bytes([4, 0x80 | 20]) + frame(17, b"r", REPLY, 0))

# net_hello: [ranks-1 | rank << 4][one byte per rank][hello][entries or a peer table].
write("net_hello", "mesh_from_higher", bytes([3 | 0 << 4, 1, 1, 1, 1]) + hello(4, 2, 0))
write("net_hello", "channel_registered", bytes([3 | 0 << 4, 1, 2, 0x42, 1]) +
      hello(4, 2, 0, purpose=2, channel=1) + entry("127.0.0.1", 40001, 2))
write("net_hello", "channel_unknown_count", bytes([2 | 1 << 4, 0x1f, 0x1f, 0x1f]) +
      hello(3, 2, 1, purpose=2, channel=3))
table = struct.pack("<I", 3) + entry("10.0.0.1", 5000, 1) + entry("node-b", 5001, 1) + \
    entry("node-c.example", 5002, 4)
write("net_hello", "peer_table", bytes([2 | 0 << 4, 1, 1, 1]) + hello(3, 1, 0) + table)

# net_handshake: [ranks-2 | rank * 7] then the connector's bytes.
write("net_handshake", "hello_and_proof", bytes([2]) + frame(HELLO, hello(4, 2, 0)) +
      frame(PROOF, bytes(32)))
write("net_handshake", "channel_hello", bytes([1 + 7]) +
      frame(HELLO, hello(3, 2, 1, purpose=2, channel=1)) + frame(PROOF, bytes(32)))
write("net_handshake", "wrong_cluster", bytes([0]) + frame(HELLO, hello(9, 1, 0)))
write("net_handshake", "truncated", bytes([2]) + frame(HELLO, hello(4, 2, 0))[:40])

# viewer_http: [bit 0: a viewer slot is free] then what a client sends on one connection. The
# harness's access token is fixed (viewer_http.cpp).
TOKEN = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff"
get = ("GET /?token=%s HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nUser-Agent: seed\r\n\r\n" % TOKEN)
head = ("HEAD /index.html?x=1&token=%s HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n\r\n" % TOKEN)
post = ("POST /?token=%s HTTP/1.1\r\nHost: h\r\nContent-Length: 5\r\n\r\nhello" % TOKEN)
chunked = ("POST /x?token=%s HTTP/1.1\r\nHost: h\r\nTransfer-Encoding: chunked\r\n\r\n"
           "5\r\nhello\r\n0\r\n\r\n" % TOKEN)
upgrade = ("GET /ws?token=%s HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nOrigin: http://127.0.0.1:8080\r\n"
           "Connection: Upgrade\r\nUpgrade: websocket\r\nSec-WebSocket-Version: 13\r\n"
           "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n" % TOKEN)
write("viewer_http", "page_head_post", b"\x01" + (get + head + post).encode())
write("viewer_http", "chunked_then_404", b"\x01" + (chunked + get.replace("/?", "/nope?")).encode())
write("viewer_http", "upgrade", b"\x01" + upgrade.encode())
write("viewer_http", "upgrade_no_slot", b"\x00" + upgrade.encode())
write("viewer_http", "cross_origin", b"\x01" + upgrade.replace("http://127", "http://evil.127").encode())
write("viewer_http", "no_token", b"\x01" + b"GET / HTTP/1.0\r\n\r\n")
write("viewer_http", "http10_close", b"\x01" + get.replace("HTTP/1.1", "HTTP/1.0").encode())


# viewer_ws: masked client frames after the upgrade.
def ws_frame(payload, opcode=1, fin=True, mask=b"\x11\x22\x33\x44"):
    n = len(payload)
    if n < 126:
        head = bytes([(0x80 if fin else 0) | opcode, 0x80 | n])
    elif n < 65536:
        head = bytes([(0x80 if fin else 0) | opcode, 0x80 | 126]) + struct.pack(">H", n)
    else:
        head = bytes([(0x80 if fin else 0) | opcode, 0x80 | 127]) + struct.pack(">Q", n)
    return head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


view = (b'{"type":"view","seq":3,"interacting":false,"camera":{"eye":[100,-60,90],'
        b'"target":[31.5,31.5,31.5],"up":[0,0,1],"fovy":35},"isovalue":90,"timestep":0,'
        b'"surfaces":[{"isovalue":140,"color":[0.2,0.5,0.9]}],'
        b'"mode":"iso","effects":{"phong":true,"shadows":false,"depth_cue":false},'
        b'"transfer_function":{"colormap":"grayscale","opacity":[[0,0],[0.3,0],[1,1]]},'
        b'"dvr":{"window":[0,255],"step":0.5,"method":"sampled","shading":false},'
        b'"mip":{"window":[0,255]},"diagnostic":"off","width":640,"height":480}')
mip = (b'{"type":"view","seq":7,"interacting":true,"camera":{"eye":[100,50,20],"target":[32,32,32],'
       b'"up":[0,0,1],"fovy":35},"isovalue":128.5,"timestep":0,"mode":"mip","surfaces":[],"effects":'
       b'{"shadows":true,"highlights":false,"depthCue":true},'
       b'"transfer_function":{"colormap":"hot","opacity":[[0,0],[1,1]]},'
       b'"dvr":{"window":[0,255],"step":0.5,"method":"sampled","shading":false},'
       b'"mip":{"window":[20,200]},"diagnostic":"bricks","width":64,"height":48}')
# DVR with an edited transfer function, then the same with a point out of order and one opacity
# outside [0, 1] (refused with the field's name).
dvr = (b'{"type":"view","seq":9,"interacting":true,"camera":{"eye":[100,50,20],"target":[32,32,32],'
       b'"up":[0,0,1],"fovy":35},"isovalue":60,"timestep":0,"mode":"dvr","surfaces":[],"effects":'
       b'{"shadows":false,"phong":false,"depth_cue":false},'
       b'"transfer_function":{"colormap":"viridis","opacity":[[0,0],[0.25,0.1],[0.5,0.8],[1,0.2]]},'
       b'"dvr":{"window":[10,240],"step":1.5,"method":"preintegrated","shading":true},'
       b'"mip":{"window":[0,255]},"diagnostic":"off","width":64,"height":48}')
write("viewer_ws", "view_and_snapshot", ws_frame(view) + ws_frame(b'{"type":"snapshot","seq":4}'))
write("viewer_ws", "fragmented_view", ws_frame(view[:50], fin=False) +
      ws_frame(view[50:], opcode=0) + ws_frame(b"", opcode=8))
write("viewer_ws", "ping_binary_close", ws_frame(b"ping!", opcode=9) +
      ws_frame(b"\x00\x01\x02", opcode=2) + ws_frame(b"\x03\xe8bye", opcode=8))
write("viewer_ws", "mip_old_names", ws_frame(mip, mask=b"\x00\x00\x00\x00"))
write("viewer_ws", "dvr_transfer_function", ws_frame(dvr) +
      ws_frame(dvr.replace(b"[0.5,0.8]", b"[0.2,0.8]")) + ws_frame(dvr.replace(b"[1,0.2]", b"[1,1.2]")))
write("viewer_ws", "bad_json", ws_frame(b'{"type":"view","seq":1,') + ws_frame(b"[[[[[[[[[[1]]]]]]]]]]"))
