"""Reference subscriber: subscribe REGEX with the reference LCM Python bindings, print READY,
then one JSON line per message ({"channel", "len", "pattern_ok"}: whether the payload equals
pattern(len)); exit after COUNT messages or TIMEOUT seconds.
Usage: ref_sub.py URL REGEX COUNT TIMEOUT"""
import json
import sys
import time

import lcm


def pattern(n):
    return bytes((i * 31 + 7) % 256 for i in range(n))


def main():
    url, regex, count, timeout = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    lc = lcm.LCM(url)
    got = []

    def handler(channel, data):
        got.append(channel)
        print(json.dumps({"channel": channel, "len": len(data), "pattern_ok": data == pattern(len(data))}), flush=True)

    lc.subscribe(regex, handler)
    print("READY", flush=True)
    end = time.time() + timeout
    while len(got) < count and time.time() < end:
        lc.handle_timeout(50)


if __name__ == "__main__":
    main()
