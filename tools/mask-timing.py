#!/usr/bin/env python3
"""Masks the wall-clock figures of the text that `cargo xtask run`, `sweep`
and `reproduce` print (stdin to stdout), so that two runs compare with diff:
step-time percentiles ("p50 / p99 / max" at a line's end), elapsed times
("(7.5 s)", "in 3.2 s", points/s), the capture folder given as the
argument, and runs of spaces and rule lines (column widths
follow the widest cell, timing cells included)."""
import re, sys
for line in sys.stdin:
    line = re.sub(r"[\d.]+ / [\d.]+ / [\d.]+\s*(\|?)\s*$", r"T \1", line.rstrip("\n"))
    line = re.sub(r"\d+(\.\d+)? ?(s|ms|min)\b(?=[),])", "T", line)
    line = re.sub(r"\bin \d+(\.\d+)? ?(s|ms|min)\b", "in T", line)
    line = re.sub(r"\d+(\.\d+)? points/s", "T points/s", line)
    if len(sys.argv) > 1:
        line = line.replace(sys.argv[1], "OUT")
    line = re.sub(r"-{3,}", "---", line)
    line = re.sub(r" {2,}", " ", line)
    print(line.strip())
