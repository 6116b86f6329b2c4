#!/usr/bin/env python3
"""A TCP forwarder that delays one direction of every connection by a fixed time.

processes.sh uses it where the kernel has no netem qdisc: it listens in the router's network
namespace, forwards every connection to the router, and holds each chunk an agent sends for
DELAY_MS before passing it on (in order), as netem's delay on the agent's link would. The
router's replies pass undelayed (netem delays a link's egress only).

Usage: delay_proxy.py LISTEN_HOST LISTEN_PORT UPSTREAM_HOST UPSTREAM_PORT DELAY_MS
"""
import asyncio
import sys


async def delayed(reader, writer, delay, held):
    """Forwards reader to writer, each chunk `delay` seconds after it arrived; appends the
    measured holding time of every chunk to `held`."""
    loop = asyncio.get_running_loop()
    queue = asyncio.Queue()

    async def receive():
        while True:
            data = await reader.read(65536)
            queue.put_nowait((loop.time(), data))
            if not data:
                return

    async def send():
        while True:
            arrived, data = await queue.get()
            wait = arrived + delay - loop.time()
            if wait > 0:
                await asyncio.sleep(wait)
            if not data:
                writer.close()
                return
            held.append(loop.time() - arrived)
            writer.write(data)
            await writer.drain()

    await asyncio.gather(receive(), send())


async def direct(reader, writer):
    while True:
        data = await reader.read(65536)
        if not data:
            writer.close()
            return
        writer.write(data)
        await writer.drain()


async def main():
    host, port, up_host, up_port, delay_ms = sys.argv[1:6]
    delay = float(delay_ms) / 1000.0

    async def handle(client_reader, client_writer):
        try:
            up_reader, up_writer = await asyncio.open_connection(up_host, int(up_port))
        except OSError:
            client_writer.close()
            return
        held = []
        try:
            await asyncio.gather(
                delayed(client_reader, up_writer, delay, held),
                direct(up_reader, client_writer),
            )
        except (ConnectionError, OSError):
            pass
        finally:
            up_writer.close()
            client_writer.close()
            if held:
                ms = sorted(1000.0 * h for h in held)
                print(
                    f"connection closed: {len(ms)} chunks held, min {ms[0]:.1f} ms, "
                    f"median {ms[len(ms) // 2]:.1f} ms, max {ms[-1]:.1f} ms",
                    flush=True,
                )

    server = await asyncio.start_server(handle, host, int(port))
    print(f"listening on {host}:{port}, delaying by {delay_ms} ms", flush=True)
    async with server:
        await server.serve_forever()


if __name__ == "__main__":
    asyncio.run(main())
