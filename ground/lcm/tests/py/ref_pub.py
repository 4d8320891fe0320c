"""Reference publisher: publish CHANNEL:SIZE messages (payload pattern(SIZE)) with the
reference LCM Python bindings. Usage: ref_pub.py URL CHANNEL:SIZE [CHANNEL:SIZE ...]"""
import sys
import time

import lcm


def pattern(n):
    return bytes((i * 31 + 7) % 256 for i in range(n))


def main():
    lc = lcm.LCM(sys.argv[1])
    for spec in sys.argv[2:]:
        channel, size = spec.rsplit(":", 1)
        lc.publish(channel, pattern(int(size)))
        time.sleep(0.02)


if __name__ == "__main__":
    main()
