#!/usr/bin/env python3
"""wss_client: an MQTT 3.1.1 client over websockets over TLS in the standard library alone, as a
browser dashboard connects to the central broker's wss listener (test_tls.sh). Connects,
prints "connack: N" (0 accepted, 5 not authorised), and when accepted subscribes to TOPIC and
prints the first message ("message: TOPIC PAYLOAD", a retained one comes at once) or "no
message" within 5 s. The password is read from a file. --plain: websockets without TLS (a
car's own dashboard listener; CAFILE is then unused).
Usage: wss_client.py [--plain] HOST PORT CAFILE [--user USER --password-file FILE] TOPIC"""
import argparse
import base64
import os
import socket
import ssl
import struct
import sys

ap = argparse.ArgumentParser()
ap.add_argument("host")
ap.add_argument("port", type=int)
ap.add_argument("cafile")
ap.add_argument("topic")
ap.add_argument("--user")
ap.add_argument("--password-file")
ap.add_argument("--plain", action="store_true")
a = ap.parse_args()

sock = socket.create_connection((a.host, a.port), timeout=5)
if not a.plain:
    ctx = ssl.create_default_context(cafile=a.cafile)  # the server's name is checked too
    sock = ctx.wrap_socket(sock, server_hostname=a.host)
key = base64.b64encode(os.urandom(16)).decode()
sock.sendall((f"GET / HTTP/1.1\r\nHost: {a.host}:{a.port}\r\nUpgrade: websocket\r\n"
              f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
              "Sec-WebSocket-Protocol: mqtt\r\n\r\n").encode())
buf = b""
while b"\r\n\r\n" not in buf:
    d = sock.recv(4096)
    if not d:
        sys.exit("the server closed the connection before the websocket handshake")
    buf += d
head, buf = buf.split(b"\r\n\r\n", 1)
if b" 101 " not in head.split(b"\r\n")[0] + b" ":
    sys.exit("no websocket: " + head.split(b"\r\n")[0].decode())


def send_frame(payload):
    """One masked binary frame (a client must mask, RFC 6455 5.3)."""
    mask = os.urandom(4)
    n = len(payload)
    hdr = bytes([0x82]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack("!H", n))
    sock.sendall(hdr + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))


def recv_frame():
    global buf
    while True:
        if len(buf) >= 2:
            n, off = buf[1] & 0x7F, 2
            if n == 126:
                n, off = struct.unpack("!H", buf[2:4])[0], 4
            elif n == 127:
                n, off = struct.unpack("!Q", buf[2:10])[0], 10
            if len(buf) >= off + n:
                op, data, buf = buf[0] & 0x0F, buf[off:off + n], buf[off + n:]
                return op, data
        d = sock.recv(4096)
        if not d:
            return None, b""
        buf += d


def mstr(x):
    x = x.encode()
    return struct.pack("!H", len(x)) + x


def packet(first, body):
    rl, enc = len(body), b""
    while True:
        b, rl = rl % 128, rl // 128
        enc += bytes([b | (0x80 if rl else 0)])
        if not rl:
            return bytes([first]) + enc + body


stream = b""


def next_packet():
    """(first byte, body) of the next MQTT packet, or (None, b"") when the connection ends."""
    global stream
    while True:
        if len(stream) >= 2:
            mul, rl, i = 1, 0, 1
            while i < len(stream):
                b = stream[i]
                rl, mul, i = rl + (b & 0x7F) * mul, mul * 128, i + 1
                if not b & 0x80:
                    break
            if len(stream) >= i + rl:
                p, stream = stream[:i + rl], stream[i + rl:]
                return p[0], p[i:]
        op, data = recv_frame()
        if op is None or op == 8:
            return None, b""
        stream += data


flags, payload = 0x02, mstr("wss-client-%d" % os.getpid())
if a.user:
    flags |= 0xC0
    payload += mstr(a.user) + mstr(open(a.password_file).read().splitlines()[0])
send_frame(packet(0x10, mstr("MQTT") + bytes([4, flags]) + struct.pack("!H", 30) + payload))
first, body = next_packet()
if first != 0x20:
    print("connack: none (the connection was closed)")
    sys.exit(0)
print("connack:", body[1])
if body[1] != 0:
    sys.exit(0)
send_frame(packet(0x82, struct.pack("!H", 1) + mstr(a.topic) + bytes([0])))
try:
    while True:
        first, body = next_packet()
        if first is None:
            print("closed")
            break
        if first >> 4 == 3:
            tl = struct.unpack("!H", body[:2])[0]
            print("message:", body[2:2 + tl].decode(), body[2 + tl:].decode(errors="replace"))
            break
except socket.timeout:
    print("no message")
