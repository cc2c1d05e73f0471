#!/usr/bin/python3
"""A display program for a headless LinuxCNC run (the INI's [DISPLAY] DISPLAY), driven by ``job.json`` beside the
INI: estop reset, machine on, home all joints, sample the joints at rest, run the program while sampling the
joints every 10 ms, then change a calibration parameter with halcmd (staged, then committed) and sample again.
Writes ``result.json`` beside the INI and exits, which makes the ``linuxcnc`` script shut everything down.

Runs under the system python (``/usr/bin/python3``), which has LinuxCNC's ``linuxcnc`` module; no machinedsl here.
"""

import json
import os
import subprocess
import sys
import time
import traceback

import linuxcnc


def main(ini: str) -> dict:
    folder = os.path.dirname(os.path.abspath(ini))
    with open(os.path.join(folder, "job.json")) as f:
        job = json.load(f)
    n = job["joints"]
    s = linuxcnc.stat()
    c = linuxcnc.command()
    err = linuxcnc.error_channel()
    log = []

    def joints():
        s.poll()
        return list(s.joint_actual_position[:n])

    def until(test, timeout, what):
        end = time.time() + timeout
        while time.time() < end:
            s.poll()
            if test():
                return
            time.sleep(0.01)
        raise RuntimeError(f"timed out waiting for {what}")

    def rest(seconds):
        """Mean of the joints over ``seconds`` of standing still."""
        rows = []
        end = time.time() + seconds
        while time.time() < end:
            rows.append(joints())
            time.sleep(0.01)
        return [sum(r[k] for r in rows) / len(rows) for k in range(n)]

    def halcmd(*args):
        out = subprocess.run(["halcmd", *args], capture_output=True, text=True, timeout=20)
        log.append(f"halcmd {' '.join(args)} -> {out.returncode} {out.stdout.strip()} {out.stderr.strip()}")
        return out.stdout.strip()

    c.state(linuxcnc.STATE_ESTOP_RESET)
    c.wait_complete()
    c.state(linuxcnc.STATE_ON)
    c.wait_complete()
    until(lambda: s.task_state == linuxcnc.STATE_ON, 10, "machine on")
    c.mode(linuxcnc.MODE_MANUAL)
    c.wait_complete()
    c.home(-1)
    c.wait_complete()
    until(lambda: all(s.homed[:n]), 30, "all joints homed")
    time.sleep(job["settle"])
    home = rest(0.3)
    c.mode(linuxcnc.MODE_AUTO)
    c.wait_complete()
    c.program_open(job["program"])
    c.wait_complete()
    c.auto(linuxcnc.AUTO_RUN, 0)
    until(lambda: s.interp_state != linuxcnc.INTERP_IDLE, 10, "the program to start")
    samples = []
    start = time.time()
    while True:
        s.poll()
        samples.append([time.time() - start, s.motion_line] + list(s.joint_actual_position[:n]))
        if s.interp_state == linuxcnc.INTERP_IDLE:
            break
        if time.time() - start > job["timeout"]:
            raise RuntimeError("the program did not end in time")
        time.sleep(0.01)
    time.sleep(job["settle"])
    before = rest(0.3)
    for pin, value in job["setp"]:
        halcmd("setp", pin, repr(value))
    time.sleep(job["settle"])
    staged = rest(0.3)
    commits_before = halcmd("getp", job["commit"].replace(".load", ".commits"))
    halcmd("setp", job["commit"], "1")
    time.sleep(job["settle"])
    after = rest(0.3)
    commits_after = halcmd("getp", job["commit"].replace(".load", ".commits"))
    load_after = halcmd("getp", job["commit"])
    messages = []
    while True:
        e = err.poll()
        if not e:
            break
        messages.append(str(e[1]))
    return {"home": home, "samples": samples, "before": before, "staged": staged, "after": after,
            "commits": [commits_before, commits_after], "load_after": load_after, "errors": messages, "log": log}


if __name__ == "__main__":
    ini = sys.argv[sys.argv.index("-ini") + 1]
    out = os.path.join(os.path.dirname(os.path.abspath(ini)), "result.json")
    try:
        result = main(ini)
    except Exception:  # the test reads the reason from result.json
        result = {"failure": traceback.format_exc()}
    with open(out, "w") as f:
        json.dump(result, f)
