"""Builds the small pipeline the Python and browser tests share, with the `sinew` CLI.

A 2,000-vertex synthetic actor (400 dataset frames), its puppet, a 60-frame 4-camera shot with
plates, triangulated and stabilised markers, the CLI's solve (with meshes.npy), a pose-only solve
for A/B, and `sinew review --compare` (report.html, review.html and its plates).

Usage: make_fixture.py SINEW_BINARY OUT_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import time


def run(args, log):
    start = time.monotonic()
    proc = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seconds = time.monotonic() - start
    log.append({"command": " ".join(args[1:]), "seconds": round(seconds, 2)})
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout)
        raise SystemExit("make_fixture: failed (%d): %s" % (proc.returncode, " ".join(args)))
    return proc.stdout


def main():
    sinew, out = sys.argv[1], sys.argv[2]
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    p = lambda *parts: os.path.join(out, *parts)
    log = []
    run([sinew, "-q", "synth", "actor", "--vertices", "2000", "--frames", "400", "--threads", "2",
         "--out", p("synth")], log)
    run([sinew, "-q", "train", "--actor", p("synth", "actor"), "--dataset", p("synth", "dataset"),
         "--ae-epochs", "60", "--threads", "2", "--out", p("puppet")], log)
    run([sinew, "-q", "synth", "shot", "--actor", p("synth"), "--frames", "60", "--seed", "5",
         "--plates", "--threads", "2", "--out", p("shot")], log)
    run([sinew, "-q", "triangulate", "--shot", p("shot"), "--actor", p("synth", "actor")], log)
    solve = [sinew, "-q", "solve", "--puppet", p("puppet"), "--shot", p("shot"),
             "--window", "30", "--overlap", "8"]
    run(solve + ["--write-meshes", "--out", p("solve")], log)
    run(solve + ["--pose-only", "--out", p("solve_pose_only")], log)
    run([sinew, "-q", "review", "--actor", p("synth", "actor"), "--shot", p("shot"),
         "--puppet", p("puppet"), "--solve", p("solve"), "--compare", p("solve_pose_only"),
         "--every", "20", "--out", p("review")], log)
    with open(p("fixture.json"), "w") as f:
        json.dump({"commands": log}, f, indent=1)
    for entry in log:
        print("%6.1f s  sinew %s" % (entry["seconds"], entry["command"]))


if __name__ == "__main__":
    main()
