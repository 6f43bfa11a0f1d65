#!/usr/bin/env python3
"""The median TCP round trip of a small message, as MPI's TCP transport pays it: the
latency term of docs/mpi.md's model of a batch across hosts.

    python3 benches/tcp_round_trip.py serve PORT           (on one host)
    python3 benches/tcp_round_trip.py ping ADDRESS PORT [N] (on another, or the same)

Prints the median and the 10th/90th percentiles in µs, over N (2000) round trips of
64 bytes with Nagle off, after 200 to warm up.
"""
import socket
import statistics
import sys
import time

SIZE = 64


def serve(port):
    with socket.create_server(("0.0.0.0", port)) as server:
        conn, _ = server.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with conn:
            while True:
                data = conn.recv(SIZE, socket.MSG_WAITALL)
                if not data:
                    return
                conn.sendall(data)


def ping(address, port, n):
    with socket.create_connection((address, port)) as conn:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        message = bytes(SIZE)
        times = []
        for i in range(n + 200):
            started = time.perf_counter_ns()
            conn.sendall(message)
            conn.recv(SIZE, socket.MSG_WAITALL)
            if i >= 200:
                times.append((time.perf_counter_ns() - started) / 1e3)
    deciles = statistics.quantiles(times, n=10)
    print(f"{address}: median {statistics.median(times):.1f} µs, "
          f"10% {deciles[0]:.1f} µs, 90% {deciles[-1]:.1f} µs, {n} round trips")


if __name__ == "__main__":
    if sys.argv[1:2] == ["serve"]:
        serve(int(sys.argv[2]))
    elif sys.argv[1:2] == ["ping"]:
        ping(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]) if len(sys.argv) > 4 else 2000)
    else:
        sys.exit(__doc__)
