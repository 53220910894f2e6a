"""Bad input across the command line: every command and every file the twin reads.

Each case runs ``twin`` in a fresh folder holding the files below and checks the contract of
the README's "Errors": exit code 2, nothing on stdout, exactly one line on stderr
starting ``twin: error:`` that names the problem and what is expected, and the folder
unchanged afterwards (no partial output, no new folder, existing files untouched). The
per-module refusals (tests/test_params.py, test_paths.py, test_sweep.py, ...) pin the library
messages; this table pins that each reaches the user the same way from every command.
A few cases also run through a real ``python -m twin`` process, to prove there is no traceback.
"""

import hashlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

FILES = {
    # parameter files (TOML)
    "lead_1km.toml": "[x]\nlead_m = 1000.0\n",
    "timestep_above_servo.toml": "[sim]\ntimestep_s = 0.002\n",
    "servo_not_multiple.toml": "[sim]\ntimestep_s = 0.0003\n",
    "nan.toml": "[y]\nT_M = nan\n",
    "inf.toml": "[coupling]\nk_wx_uy = inf\n",
    "zero_mass.toml": "[x]\ncarriage_mass_kg = 0\n",
    "negative.toml": "[y]\nT_M = -0.01\n",
    "wrong_type.toml": "[x]\nK_M = \"fast\"\n",
    "unknown_key.toml": "[x]\nleed_m = 0.005\n",
    "unknown_section.toml": "[z]\n",
    "drive_faster_than_a_step.toml": "[x]\nT_M = 1e-9\n",
    "timestep_under_resolves.toml": "[sim]\ntimestep_s = 0.0005\n",
    "rotor_without_inertia.toml": "[x]\nrotor_inertia_kg_m2 = 1e-300\nscrew_inertia_kg_m2 = 0\n",
    "small_travel.toml": "[x]\ntravel_min_m = -0.005\ntravel_max_m = 0.005\n",
    "not_toml.toml": "[x\n",
    # experiment files (TOML)
    "exp_unknown_controller.toml": "[sweep]\ncontroller = [\"pid\"]\n",
    "exp_unknown_path.toml": "[sweep]\npath = [\"oval\"]\n",
    "exp_nan.toml": "[sweep]\nsize_mm = [nan]\n",
    "exp_wrong_type.toml": "[sweep]\nseed = \"one\"\n",
    "exp_unknown_friction.toml": "[friction]\ncoulomb = [1.0]\n",
    "exp_negative.toml": "[friction]\nviscous_n_s_m = [-1.0]\n",
    "exp_outside_travel.toml": "[sweep]\nsize_mm = [400.0]\n",
    "exp_not_a_table.toml": "sweep = 3\n",
    # CSV logs
    "missing_column.csv": "time_s,u_x_v,u_y_v,theta_x_rad\n0,1,1,0\n",
    "inf.csv": "time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad\n0,1,inf,0,0\n",
    "text.csv": "time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad\n0,1,one,0,0\n",
    "counts.csv": "time_s,u_x_v,u_y_v,theta_x_counts,theta_y_counts\n0,1,1,0,0\n",
    # model files (JSON from twin identify)
    "model_missing_coupling.json": '{"x": {"K_M": 25.8, "T_M": 0.0245}, "y": {"K_M": 24.9, "T_M": 0.0114}}',
    "model_nan.json": '{"x": {"K_M": NaN, "T_M": 0.0245}, "y": {"K_M": 24.9, "T_M": 0.0114}, '
                      '"coupling": {"k_wx_uy": 26.65, "k_wy_ux": 24.46}}',
    "model_negative.json": '{"x": {"K_M": -25.8, "T_M": 0.0245}, "y": {"K_M": 24.9, "T_M": 0.0114}, '
                           '"coupling": {"k_wx_uy": 26.65, "k_wy_ux": 24.46}}',
    "model_wrong_type.json": '{"A": "eye(4)", "B": [[1, 0], [0, 0], [0, 1], [0, 0]]}',
    "model_missing_b.json": '{"A": [[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]]}',
    "model_not_json.json": '{"x": ',
    "model_list.json": "[1, 2]",
    # existing outputs
    "existing.rrd": "not a recording",
    "existing.json": "{}",
    "not_a_sweep.csv": "a,b\n1,2\n",
}
HEADER = '{"twin_sweep": 1, "sweep_id": "0123456789abcdef", "spec": {}}\n'
FILES.update({
    # nesting deep enough to exhaust Python's recursion, and nesting that does not but must still be one short line
    "deep.toml": "[x]\nK_M = " + "[" * 5000 + "]" * 5000 + "\n",
    "deep_exp.toml": "[sweep]\nsize_mm = " + "[" * 5000 + "]" * 5000 + "\n",
    "nested.toml": "[x]\nK_M = " + "[" * 200 + "1" + "]" * 200 + "\n",
    "deep.json": '{"x": ' + "[" * 100_000 + "]" * 100_000 + "}",
    # numeric extremes
    "noise_overflow.toml": "[x]\nencoder_noise_counts = 1.7e308\n",
    "exp_huge_feed.toml": "[sweep]\nfeed_mm_s = 1e300\n",
    # CSV limits
    "bigfield.csv": "time_s,u_x_v,u_y_v,theta_x_rad,theta_y_rad\n0," + "1" * 200_000 + ",1,0,0\n",
    # what an earlier version's sweep journal, a table or a database can hold when damaged or foreign
    "jnull.csv.journal.jsonl": "null\n",
    "jlist.csv.journal.jsonl": "[1, 2]\n",
    "jrow.csv.journal.jsonl": HEADER + "[1]\n",
    "jkeys.csv.journal.jsonl": HEADER + '{"row": {"point_id": "a"}}\n',
    "cut.csv": "sweep_id,point_id,index,controller\n0123456789abcdef,a1,0\n",
    "garbage.csv.sqlite": "not a database " * 100,
    "notes.txt": "my notes\n",
    "bigfield_trace.csv": "direction,angle_deg,radial_um\ncw," + "1" * 200_000 + ",1\n",
    "mine_fit.png": "a plot of mine",
    "mine2.rrd": "a recording of mine",
})
BINARY = {"binary.toml": b"\xff\xfe[x]", "binary.csv": b"\xff\xfe\x00", "binary.json": b"\xff\xfe{}",
          "jbin.csv.journal.jsonl": HEADER.encode() + b"\xff\xfe\n"}
LONG = "a" * 300

P = r"'(?:\./)?{}'"  # how messages quote a file name

CASES = [
    # --- parameter file, through every command that reads one
    ("params-lead-1km", ["model", "--params", "lead_1km.toml"], r"\[x\] lead_m must be between 0\.0001 and 0\.1 m; got 1000\.0"),
    ("params-timestep-above-servo", ["identify", "--params", "timestep_above_servo.toml"],
     r"\[sim\] timestep_s must not exceed servo_period_s; got 0\.002 s > 0\.001 s"),
    ("params-servo-not-multiple", ["design", "--params", "servo_not_multiple.toml"],
     r"\[sim\] servo_period_s must be an integer multiple of timestep_s; got 0\.001 s / 0\.0003 s"),
    ("params-nan", ["run", "--params", "nan.toml"], r"\[y\] T_M must be finite; got nan"),
    ("params-inf", ["reproduce", "--params", "inf.toml"], r"\[coupling\] k_wx_uy must be finite; got inf"),
    ("params-zero-mass", ["sweep", "--params", "zero_mass.toml"],
     r"\[x\] carriage_mass_kg must be a positive finite number \(kg\); got 0\.0"),
    ("params-negative", ["model", "--params", "negative.toml"], r"\[y\] T_M must be a positive finite number \(s\); got -0\.01"),
    ("params-wrong-type", ["run", "--params", "wrong_type.toml"], r"\[x\] K_M must be a number; got str 'fast'"),
    ("params-unknown-key", ["sweep", "--params", "unknown_key.toml"], r"unknown key 'leed_m' in \[x\]; expected one of K_M, T_M,"),
    ("params-unknown-section", ["identify", "--params", "unknown_section.toml"],
     r"unknown section \[z\] in the parameter file; expected one of x, y, coupling, drive, geometry, load, sim"),
    ("params-drive-faster-than-a-step", ["design", "--params", "drive_faster_than_a_step.toml"],
     r"^twin: error: the X drive pole 1/T_M \(time constant 1e-09 s\) needs a physics step of at most 1e-09 s "
     r"\(\|lambda\|\*h <= 1\), below the shortest the twin takes \(1e-06 s\); expected a softer or slower machine"),
    ("params-timestep-under-resolves", ["run", "--params", "timestep_under_resolves.toml"],
     r"\[sim\] timestep_s = 0\.0005 s under-resolves the Y axial mode at 923\.1 Hz \(omega\*h = 2\.9, at most 2 is "
     r"accepted\); expected timestep_s <= 0\.00034 s or leave it out to let the twin choose$"),
    ("params-rotor-without-inertia", ["model", "--params", "rotor_without_inertia.toml"],
     # A rotor without inertia is caught as the two-mass drive's mode it would give, before MuJoCo sees it.
     r"the X axial mode at [\d.e+]+ Hz needs a physics step of at most .* s \(omega\*h <= 0\.6\), below the shortest "
     r"the twin takes \(1e-06 s\)"),
    ("params-not-toml", ["reproduce", "--params", "not_toml.toml"], P.format("not_toml.toml") + r" is not valid TOML: "),
    ("params-not-utf8", ["run", "--params", "binary.toml"], P.format("binary.toml") + r" is not UTF-8 text; expected a TOML file"),
    ("params-missing", ["sweep", "--params", "nope.toml"], P.format("nope.toml") + r" not found; expected a TOML file"),
    ("params-folder", ["design", "--params", "."], r"parameter file '\.' is a folder; expected a TOML file"),
    # --- paths outside travel, from the machine or from the flags
    ("travel-run", ["run", "--params", "small_travel.toml"],
     r"circle of radius 10 mm from \(0, 0\) mm leaves the X travel \[-5, 5\] mm \(reaches -20 mm\)"),
    ("travel-sweep", ["sweep", "--params", "small_travel.toml"], r"leaves the X travel \[-5, 5\] mm"),
    ("travel-reproduce", ["reproduce", "--params", "small_travel.toml", "--out", "out"], r"leaves the X travel \[-5, 5\] mm"),
    ("travel-step", ["run", "--path", "step", "--size-mm", "160"],
     r"step of 160 mm on both from \(0, 0\) mm leaves the X travel \[-150, 150\] mm \(reaches 160 mm\)"),
    ("travel-experiment-file", ["sweep", "--config", "exp_outside_travel.toml"], r"circle of radius 400 mm .* leaves the X travel"),
    # --- experiment file
    ("exp-unknown-controller", ["sweep", "--config", "exp_unknown_controller.toml"],
     r"unknown controller 'pid' in experiment file 'exp_unknown_controller\.toml'; expected one of pole-placement,"),
    ("exp-unknown-path", ["sweep", "--config", "exp_unknown_path.toml"], r"unknown path 'oval' in .*; expected one of step, circle, square"),
    ("exp-nan", ["sweep", "--config", "exp_nan.toml"], r"size_mm must be finite numbers of mm; got nan"),
    ("exp-wrong-type", ["sweep", "--config", "exp_wrong_type.toml"], r"seed must be a non-negative integer; got 'one'"),
    ("exp-unknown-key", ["sweep", "--config", "exp_unknown_friction.toml"],
     r"unknown friction key 'coulomb' in .*; expected one of coulomb_n, "),
    ("exp-negative", ["sweep", "--config", "exp_negative.toml"], r"friction\.viscous_n_s_m must be non-negative numbers of N s/m; got -1\.0"),
    ("exp-not-a-table", ["sweep", "--config", "exp_not_a_table.toml"], r"sweep must be a table \[sweep\]; got int 3"),
    ("exp-not-toml", ["sweep", "--config", "not_toml.toml"], r"experiment file 'not_toml\.toml' is not valid TOML"),
    ("exp-missing", ["sweep", "--config", "nope.toml"], r"experiment file 'nope\.toml' not found; expected a TOML file"),
    # --- CSV log
    ("csv-missing-column", ["identify", "--data", "missing_column.csv"],
     r"data file 'missing_column\.csv' has no column 'theta_y_rad'; expected the columns time_s, u_x_v, u_y_v and"),
    ("csv-inf", ["identify", "--data", "inf.csv"], r"line 2 of data file 'inf\.csv', column 'u_y_v' is 'inf'; expected finite numbers"),
    ("csv-text", ["identify", "--data", "text.csv"], r"line 2 of data file 'text\.csv', column 'u_y_v': 'one' is not a number"),
    ("csv-not-utf8", ["identify", "--data", "binary.csv"], r"data file 'binary\.csv' is not UTF-8 text; expected a CSV file"),
    ("csv-counts-without-counts-per-rev", ["identify", "--data", "counts.csv"],
     r"gives the angles in encoder counts; expected the counts per rev"),
    ("csv-negative-counts-per-rev", ["identify", "--data", "counts.csv", "--counts-per-rev=-4000"],
     r"--counts-per-rev takes one positive whole number or two \(x,y\); got '-4000'"),
    ("csv-missing", ["identify", "--data", "nope.csv"], r"data file 'nope\.csv' not found; expected a CSV file"),
    ("csv-validation-missing", ["identify", "--data", "log.csv", "--counts-per-rev", "4000", "--validation-data", "nope.csv"],
     r"data file 'nope\.csv' not found; expected a CSV file"),
    # --- model file from identification, through every command that reads one
    ("model-missing-key", ["design", "--model", "model_missing_coupling.json"],
     r"has no coupling\.k_wx_uy; expected A and B, or x, y and coupling"),
    ("model-nan", ["run", "--model", "model_nan.json"], r"x\.K_M must be a positive finite number; got nan"),
    ("model-negative", ["sweep", "--model", "model_negative.json"], r"x\.K_M must be a positive finite number; got -25\.8"),
    ("model-wrong-type", ["design", "--model", "model_wrong_type.json"], r"A must be a 4x4 array of numbers"),
    ("model-missing-b", ["run", "--model", "model_missing_b.json"], r"has A but no B; expected both"),
    ("model-not-json", ["run", "--model", "model_not_json.json"], r"is not valid JSON: "),
    ("model-not-an-object", ["design", "--model", "model_list.json"], r"must hold a JSON object; got list"),
    # --- names
    ("unknown-path", ["run", "--path", "circl"], r"unknown path 'circl'; expected one of step, circle, square"),
    ("unknown-controller", ["run", "--controller", "lqr"], r"unknown controller 'lqr'; expected one of pole-placement, lqr-energy,"),
    ("unknown-command", ["frobnicate"], r"invalid choice: 'frobnicate' \(choose from 'model', 'identify', 'design', 'run',"),
    ("unknown-option", ["model", "--bogus"], r"unrecognized arguments: --bogus"),
    # --- NaN, inf, zero, negative and out-of-range flags
    ("flag-inf-feed", ["run", "--feed-mm-s", "inf"], r"argument --feed-mm-s: 'inf' is not finite; expected a finite number"),
    ("flag-zero-accel", ["run", "--accel-mm-s2", "0"], r"acceleration must be a positive finite number of mm/s\^2; got 0\.0"),
    ("flag-minus-inf-size", ["run", "--size-mm=-inf"], r"argument --size-mm: '-inf' is not finite; expected a finite number"),
    ("flag-inf-position-weight", ["design", "--position-weight", "inf"], r"argument --position-weight: 'inf' is not finite"),
    ("flag-nan-pole", ["design", "--poles=-80,-80,-120,nan"], r"argument --poles: item 4 of '-80,-80,-120,nan': 'nan' is not finite"),
    ("flag-right-half-plane-pole", ["design", "--poles=10,-80,-120,-120"],
     r"--poles: 10 rad/s is not in the left half-plane \(Re < 0\), .*pass --allow-unstable"),
    ("flag-inf-duration", ["identify", "--duration-s", "inf"], r"argument --duration-s: 'inf' is not finite"),
    ("flag-zero-duration", ["identify", "--duration-s", "0"], r"--duration-s must be a positive number of seconds; got 0\.0"),
    ("flag-huge-duration", ["identify", "--duration-s", "1e9"], r"--duration-s must be at most 3600 s; got 1000000000\.0"),
    ("flag-nan-feed-reproduce", ["reproduce", "--feed-mm-s", "nan"], r"argument --feed-mm-s: 'nan' is not finite"),
    ("flag-negative-accel-reproduce", ["reproduce", "--accel-mm-s2=-5"], r"--accel-mm-s2 must be a positive number; got -5\.0"),
    ("flag-nan-size-sweep", ["sweep", "--size-mm", "nan"], r"argument --size-mm: item 1 of 'nan': 'nan' is not finite"),
    ("flag-inf-feed-sweep", ["sweep", "--feed-mm-s", "inf"], r"argument --feed-mm-s: 'inf' is not finite"),
    ("flag-negative-seed-identify", ["identify", "--seed", "-1"], r"argument --seed: expected a whole number from 0 to 2\*\*63 - 1; got '-1'"),
    ("flag-text-seed-run", ["run", "--seed", "one"], r"argument --seed: expected a whole number from 0 to 2\*\*63 - 1; got 'one'"),
    ("flag-float-seed-reproduce", ["reproduce", "--seed", "1e3"], r"argument --seed: expected a whole number .*; got '1e3'"),
    ("flag-huge-seed-sweep", ["sweep", "--seed", str(2**64)], r"argument --seed: expected a whole number from 0 to 2\*\*63 - 1"),
    ("flag-text-workers", ["sweep", "--workers", "two"], r"argument --workers: 'two' is not a whole number; expected ASCII digits"),
    ("flag-bad-scheduler", ["sweep", "--scheduler", "foo", "--out", "s.csv"],
     r"--scheduler must be a Dask scheduler address such as tcp://HOST:PORT; got 'foo'"),
    ("flag-delay-gone", ["run", "--delay-ticks", "1"], r"unrecognized arguments: --delay-ticks 1"),
    # --- output files and folders
    ("existing-recording", ["run", "--rrd", "existing.rrd"], r"recording 'existing\.rrd' already exists; pass --force to overwrite it"),
    ("existing-model-file", ["identify", "--out", "existing.json"], r"model file 'existing\.json' already exists; pass --force"),
    ("existing-other-table", ["sweep", "--out", "not_a_sweep.csv"], r"'not_a_sweep\.csv' .*choose another --out or pass --force"),
    ("table-suffix", ["sweep", "--out", "sweep.txt"], r"output file 'sweep\.txt' must end in \.parquet or \.csv; got '\.txt'"),
    ("rrd-missing-folder-run", ["run", "--rrd", "missing/run.rrd"],
     r"the folder of recording 'missing/run\.rrd' does not exist; create it or choose another path"),
    ("rrd-missing-folder-sweep", ["sweep", "--out", "s.csv", "--rrd", "missing/sweep.rrd"],
     r"the folder of recording 'missing/sweep\.rrd' does not exist"),
    ("rrd-missing-view", ["view", "missing/run.rrd"], r"recording 'missing/run\.rrd' not found; expected an \.rrd file"),
    ("rrd-not-a-recording", ["view", "existing.rrd"], r"'existing\.rrd' is not a readable Rerun recording"),
    ("out-missing-folder-identify", ["identify", "--out", "missing/model.json"], r"the folder of model file 'missing/model\.json' does not exist"),
    ("out-missing-folder-sweep", ["sweep", "--out", "missing/sweep.parquet"], r"the folder of sweep table 'missing/sweep\.parquet' does not exist"),
    ("out-missing-parent-reproduce", ["reproduce", "--out", "missing/out"],
     r"the parent of output folder 'missing/out' does not exist; create it or choose another folder"),
    ("out-is-a-folder", ["run", "--rrd", "."], r"recording '\.' is a folder; expected a file path"),
    ("out-is-a-file", ["reproduce", "--out", "existing.json"], r"output folder 'existing\.json' is a file; expected a folder"),
    # --- designs that cannot be made or run
    ("poles-for-another-controller", ["run", "--poles=-1,-2,-3,-4", "--controller", "lqr-energy"],
     r"--poles sets the pole-placement design; it does not apply to --controller lqr-energy"),
    ("design-lqr-weights-at-the-float-limit", ["design", "--q", "1e308,1e308,1e308,1e308", "--r", "1e-308,1e-308"],
     r"the LQR Riccati equation has no stabilising solution"),
    # --- names longer than the file system allows, for every output and input path
    ("long-name-run-rrd", ["run", "--rrd", LONG + ".rrd"],
     r"the name of recording 'a{60}…a{36}\.rrd' \(304 characters\) is longer than the file system allows"),
    ("long-name-identify-out", ["identify", "--out", LONG + ".json"], r"the name of model file .* is longer than the"),
    ("long-name-sweep-out", ["sweep", "--out", LONG + ".csv"], r"the name of sweep table .* is longer than the file"),
    ("long-name-sweep-derived", ["sweep", "--out", "a" * 230 + ".csv", "--no-rrd", "--no-plots"],
     r"the name of sweep table .* is 274 bytes long with the 40 bytes of the files written beside it; the file "
     r"system allows 255: choose a shorter name"),
    ("long-name-sweep-rrd", ["sweep", "--out", "s.csv", "--rrd", LONG + ".rrd"], r"the name of recording .* is longer"),
    ("long-name-reproduce-out", ["reproduce", "--out", LONG], r"the name of output folder .* is longer than the file"),
    ("long-folder-run-rrd", ["run", "--rrd", LONG + "/run.rrd"],
     r"the name of recording 'a+…a+/run\.rrd' \(308 characters\) is longer than the file system allows"),
    ("long-name-params", ["model", "--params", LONG + ".toml"],
     r"the name of parameter file .* is longer than the file system allows; expected a TOML file"),
    ("long-name-data", ["identify", "--data", LONG + ".csv"], r"the name of data file .* is longer than the file"),
    ("long-name-view", ["view", LONG + ".rrd"], r"the name of recording .* is longer than the file system allows"),
    # --- nesting deep enough to exhaust recursion, in every file parser
    ("deep-params", ["model", "--params", "deep.toml"],
     r"parameter file 'deep\.toml' nests arrays or tables too deeply to read; expected a TOML file of a few levels"),
    ("deep-experiment", ["sweep", "--config", "deep_exp.toml"], r"experiment file 'deep_exp\.toml' nests arrays or"),
    ("deep-model", ["design", "--model", "deep.json"], r"model file 'deep\.json' nests arrays or objects too deeply"),
    ("nested-params-value", ["model", "--params", "nested.toml"],
     r"\[x\] K_M must be a number; got list \[\[\[\[\.\.\.\]\]\]\]$"),
    # --- numeric extremes
    ("noise-overflows-the-quantiser", ["run", "--params", "noise_overflow.toml"],
     r"\[x\] encoder_noise_counts must be at most 1e\+09 counts \(the encoder's quantiser cannot round more\); "
     r"got 1\.7e\+308"),
    ("csv-step-1e-200", ["identify", "--data", "step_1e-200.csv", "--counts-per-rev", "4000"],
     r"data file 'step_1e-200\.csv' has a sample period of 1\.0\d*e-200 s; expected one from 1e-06 s to 1 s"),
    ("csv-step-1e290", ["identify", "--data", "step_1e290.csv", "--counts-per-rev", "4000"],
     r"line 3 of data file 'step_1e290\.csv', column 'time_s' is 1e\+290 s; expected a time stamp of magnitude at "
     r"most 1e\+10 s"),
    ("exp-huge-feed", ["sweep", "--config", "exp_huge_feed.toml"], r"feed must be at most 1e\+06 mm/s; got 1e\+300 mm/s"),
    ("flag-huge-feed-square", ["run", "--path", "square", "--feed-mm-s", "1e300"],
     r"feed must be at most 1e\+06 mm/s; got 1e\+300 mm/s"),
    ("flag-huge-accel-step", ["run", "--path", "step", "--accel-mm-s2", "1e300"],
     r"acceleration must be at most 1e\+09 mm/s\^2; got 1e\+300 mm/s\^2"),
    # --- CSV limits and bytes that are not UTF-8
    ("csv-field-over-the-limit", ["identify", "--data", "bigfield.csv"],
     r"line 2 of data file 'bigfield\.csv' cannot be read as CSV \(field larger than field limit \(131072\)\)"),
    ("model-not-utf8", ["run", "--model", "binary.json"], r"model file 'binary\.json' is not UTF-8 text"),
    ("exp-not-utf8", ["sweep", "--config", "binary.toml"], r"experiment file 'binary\.toml' is not UTF-8 text"),
    # --- inputs that are not regular files (FIFOs: test_a_fifo_is_refused_without_blocking)
    ("data-folder", ["identify", "--data", "."], r"data file '\.' is a folder; expected a CSV file"),
    ("model-folder", ["design", "--model", "."], r"model file '\.' is a folder; expected the JSON"),
    ("view-folder", ["view", "."], r"recording '\.' is a folder; expected an \.rrd file"),
    ("view-device", ["view", "/dev/null"], r"recording '/dev/null' is a device, not a regular file"),
    # --- schedulers: anything but tcp://HOST:PORT, refused before a client is made
    ("scheduler-inproc", ["sweep", "--scheduler", "inproc://x", "--out", "s.csv"],
     r"--scheduler must be a Dask scheduler address such as tcp://HOST:PORT; got 'inproc://x' \(the scheme "
     r"'inproc' is not supported; expected tcp\)"),
    ("scheduler-ucx", ["sweep", "--scheduler", "ucx://h:1", "--out", "s.csv"], r"the scheme 'ucx' is not supported"),
    ("scheduler-tls", ["sweep", "--scheduler", "tls://h:1", "--out", "s.csv"], r"the scheme 'tls' is not supported"),
    ("scheduler-ws", ["sweep", "--scheduler", "ws://127.0.0.1:1", "--out", "s.csv"], r"the scheme 'ws' is not"),
    ("scheduler-no-port", ["sweep", "--scheduler", "tcp://h", "--out", "s.csv"], r"got 'tcp://h' \(no port from 1"),
    ("scheduler-port-0", ["sweep", "--scheduler", "h:0", "--out", "s.csv"], r"got 'h:0' \(no port from 1 to 65535\)"),
    ("scheduler-port-range", ["sweep", "--scheduler", "tcp://h:99999", "--out", "s.csv"], r"Port out of range"),
    ("scheduler-path", ["sweep", "--scheduler", "tcp://h:1/x", "--out", "s.csv"], r"nothing but the host and the port"),
    # --- sweep files: damaged or foreign journals, tables and databases (before any design or point)
    ("journal-null-header", ["sweep", "--out", "jnull.csv"],
     r"line 1 of sweep journal 'jnull\.csv\.journal\.jsonl' is None; expected a twin sweep journal's header .*; "
     r"pass --force to set the journal aside and start over"),
    ("journal-list-header", ["sweep", "--out", "jlist.csv"], r"line 1 of sweep journal .* is \[1, 2\]; expected"),
    ("journal-row-not-an-object", ["sweep", "--out", "jrow.csv"],
     r"line 2 of sweep journal 'jrow\.csv\.journal\.jsonl' is \[1\]; expected \{\"row\": \{\.\.\.\}\}"),
    ("journal-row-lacks-keys", ["sweep", "--out", "jkeys.csv"],
     r"line 2 of sweep journal 'jkeys\.csv\.journal\.jsonl' lacks the columns sweep_id, index, controller, path …; "
     r"expected every column"),
    ("journal-not-utf8", ["sweep", "--out", "jbin.csv"], r"line 2 of sweep journal 'jbin\.csv\.journal\.jsonl' is "
                                                           r"not UTF-8 text"),
    ("journal-a-folder", ["sweep", "--out", "jdir.csv"],
     r"sweep journal 'jdir\.csv\.journal\.jsonl' is a folder; expected the journal of a twin sweep"),
    ("table-cut-mid-row", ["sweep", "--out", "cut.csv"],
     r"'cut\.csv' exists and is not a twin sweep table \(line 2 of sweep table 'cut\.csv' has 3 fields, the header "
     r"4; the file is cut short or not a sweep table\); choose another --out or pass --force to replace it"),
    ("table-without-the-columns", ["sweep", "--out", "not_a_sweep.csv"],
     r"row 1 of sweep table 'not_a_sweep\.csv' lacks the columns sweep_id, point_id, index, controller …"),
    ("database-garbage", ["sweep", "--out", "garbage.csv"],
     r"the sweep database 'garbage\.csv\.sqlite' is not a readable SQLite database \(file is not a database\); "
     r"move it away, choose another --out, or pass --force to set it aside and start over"),
    ("database-of-another-application", ["sweep", "--out", "other.csv"],
     r"the sweep database 'other\.csv\.sqlite' is an SQLite database of something else, not a twin sweep store "
     r"\(tables inventory\)"),
    # --- sweep outputs that exist and are not the sweep's: refused before any point runs
    ("sweep-rrd-over-notes", ["sweep", "--out", "s.csv", "--rrd", "notes.txt"],
     r"recording 'notes\.txt' already exists and this sweep did not write it; choose another path, or pass --force"),
    ("sweep-plot-of-mine", ["sweep", "--out", "mine.csv"], r"plot 'mine_fit\.png' already exists and this sweep did"),
    ("sweep-rrd-of-mine", ["sweep", "--out", "mine2.csv", "--no-plots"], r"recording 'mine2\.rrd' already exists and"),
    ("sweep-rrd-is-the-table", ["sweep", "--out", "s.csv", "--rrd", "s.csv"],
     r"--rrd 's\.csv' is also the sweep table of --out; give each output its own path"),
    # --- every file a command writes, checked before any work (the default ones too)
    ("reproduce-existing-table", ["reproduce", "--out", "prev"],
     r"output file 'prev/table1\.csv' already exists; pass --force to overwrite it"),
    ("reproduce-existing-recording", ["reproduce", "--out", "prev_rrd", "--no-identify"],
     r"output file 'prev_rrd/reproduce_square_50mm\.rrd' already exists; pass --force to overwrite it"),
    ("ballbar-field-over-the-limit", ["ballbar", "--data", "bigfield_trace.csv", "--radius-mm", "50"],
     r"line 2 of ballbar trace .bigfield_trace\.csv. cannot be read as CSV \(field larger than field limit \(131072\)\)"),
]


def _snapshot(folder: Path) -> dict:
    """Every entry below ``folder`` with a digest of each file's bytes."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


def _scaled_log(step_s: float) -> str:
    """The test log with its time column on a uniform step of ``step_s`` (it is 1 ms)."""
    lines = [ln for ln in (ROOT / "tests" / "data" / "identify_log_counts.csv").read_text().splitlines()
             if not ln.startswith("#")]
    out = [lines[0]]
    for ln in lines[1:]:
        t, rest = ln.split(",", 1)
        out.append(f"{round(float(t) * 1000) * step_s!r},{rest}")
    return "\n".join(out) + "\n"


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    import sqlite3

    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    for name, data in BINARY.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / "log.csv").write_bytes((ROOT / "tests" / "data" / "identify_log_counts.csv").read_bytes())
    for step in ("1e-200", "1e290"):
        (tmp_path / f"step_{step}.csv").write_text(_scaled_log(float(step)))
    (tmp_path / "jdir.csv.journal.jsonl").mkdir()
    for folder, name in (("prev", "table1.csv"), ("prev_rrd", "reproduce_square_50mm.rrd")):  # what an earlier run left
        (tmp_path / folder).mkdir()
        (tmp_path / folder / name).write_text("an earlier result")
    db = sqlite3.connect(tmp_path / "other.csv.sqlite")  # another application's database
    db.execute("CREATE TABLE inventory (item TEXT)")
    db.commit()
    db.close()
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _check(code, out, err, pattern):
    assert code == 2, (code, err)
    assert out == "", out
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("twin: error: "), err
    assert "Traceback" not in err
    assert re.search(pattern, lines[0]), lines[0]
    return lines[0]


@pytest.mark.parametrize("argv, pattern", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(run_cli, workdir, argv, pattern):
    before = _snapshot(workdir)
    _check(*run_cli(*argv), pattern)
    assert _snapshot(workdir) == before


def test_case_ids_are_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids))


@pytest.fixture
def unwritable(tmp_path):
    """A folder nothing can be written to: read-only permissions, or (as root, whom they do not stop)
    a read-only mount such as /sys."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        candidates = [ro, Path("/sys")]
        for folder in candidates:
            try:
                (folder / ".twin-probe").touch()
            except OSError:
                yield folder
                return
            (folder / ".twin-probe").unlink()
        pytest.skip("no unwritable folder here (root without a read-only mount)")
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("argv, pattern", [
    (["run", "--rrd", "{}/run.rrd"], r"the folder of recording '{}/run\.rrd' is not writable; choose another path"),
    (["identify", "--out", "{}/model.json"], r"the folder of model file '{}/model\.json' is not writable"),
    (["sweep", "--out", "{}/sweep.csv"], r"the folder of sweep table '{}/sweep\.csv' is not writable"),
    (["reproduce", "--out", "{}"], r"output folder '{}' is not writable; choose another folder"),
], ids=["run", "identify", "sweep", "reproduce"])
def test_an_unwritable_output_folder_is_refused_before_any_work(run_cli, workdir, unwritable, argv, pattern):
    before = _snapshot(workdir)
    argv = [a.format(unwritable) for a in argv]
    _check(*run_cli(*argv), pattern.format(re.escape(str(unwritable))))
    assert _snapshot(workdir) == before


def test_force_replaces_an_existing_recording(run_cli, workdir):
    code, _, err = run_cli("run", "--path", "step", "--size-mm", "1", "--rrd", "existing.rrd", "--force", "--json")
    assert code == 0, err
    assert (workdir / "existing.rrd").read_bytes()[:4] == b"RRF2"  # now a Rerun file
    assert not [p for p in workdir.iterdir() if p.name.startswith(".existing.rrd")]  # no temporary left


SUBPROCESS = ["params-lead-1km", "csv-text", "model-not-json", "rrd-missing-folder-run", "exp-not-a-table",
              "long-name-run-rrd", "deep-params", "csv-field-over-the-limit", "scheduler-inproc", "journal-null-header"]


@pytest.mark.parametrize("case", SUBPROCESS)
def test_a_real_process_prints_no_traceback(workdir, case):
    argv, pattern = next(c[1:] for c in CASES if c[0] == case)
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    before = _snapshot(workdir)
    r = subprocess.run([sys.executable, "-m", "twin", *argv], capture_output=True, text=True, env=env, timeout=120)
    _check(r.returncode, r.stdout, r.stderr, pattern)
    assert _snapshot(workdir) == before


def _real(argv, cwd, env=None, timeout=60, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), **(env or {})}
    return subprocess.run([sys.executable, "-m", "twin", *argv], capture_output=True, text=True, env=env, cwd=cwd,
                          timeout=timeout, **kw)


@pytest.mark.parametrize("argv, pattern", [
    (["model", "--params", "fifo"], r"parameter file 'fifo' is a named pipe \(FIFO\), not a regular file; expected a TOML"),
    (["identify", "--data", "fifo"], r"data file 'fifo' is a named pipe \(FIFO\), not a regular file; expected a CSV"),
    (["design", "--model", "fifo"], r"model file 'fifo' is a named pipe \(FIFO\), not a regular file"),
    (["sweep", "--config", "fifo"], r"experiment file 'fifo' is a named pipe \(FIFO\), not a regular file"),
    (["view", "fifo"], r"recording 'fifo' is a named pipe \(FIFO\), not a regular file; expected an \.rrd file"),
    (["plan", "fifo"], r"fifo:1: is not a regular file \(a named pipe or a device\), not a program file"),
    (["ballbar", "--data", "fifo", "--radius-mm", "50"], r"ballbar trace 'fifo' is a named pipe \(FIFO\)"),
], ids=["params", "data", "model", "experiment", "view", "gcode", "ballbar-trace"])
def test_a_fifo_is_refused_without_blocking(tmp_path, argv, pattern):
    # Before: reading a FIFO blocked until a writer came (forever). A real process, so a block fails by timeout.
    os.mkfifo(tmp_path / "fifo")
    r = _real(argv, tmp_path, timeout=60)
    _check(r.returncode, r.stdout, r.stderr, pattern)


@pytest.mark.parametrize("argv", [["model"], ["design", "--json"]], ids=["text", "json"])
def test_stdout_on_a_full_device_is_one_line_and_a_failure(tmp_path, argv):
    # Before: a traceback (OSError: [Errno 28] No space left on device) from the interpreter's flush.
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "twin", *argv], stdout=full, stderr=subprocess.PIPE, text=True,
                           cwd=tmp_path, env=env, timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stderr == "twin: error: cannot write the result to standard output: No space left on device\n"


def test_rerun_off_refuses_a_recording_before_any_work_in_one_line(run_cli, workdir, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    before = _snapshot(workdir)
    for argv in (["run", "--rrd", "r.rrd"], ["sweep", "--out", "s.csv"], ["reproduce", "--out", "out"],
                 ["ballbar", "--radius-mm", "50"]):
        _check(*run_cli(*argv), r"Rerun logging is disabled by the environment \(RERUN=off\); unset RERUN to write "
                                r"recordings, or pass --no-rrd")
    assert _snapshot(workdir) == before


def test_twin_view_of_a_truncated_recording_prints_exactly_one_line(workdir):
    # Before: Rerun's own warning (Python) and its Rust logger's WARN line came first.
    code, _, err = _run_twin_run(workdir)
    data = (workdir / "ok.rrd").read_bytes()
    (workdir / "cut.rrd").write_bytes(data[:3000])
    for env in ({}, {"RERUN": "off"}):
        r = _real(["view", "cut.rrd"], workdir, env=env)
        _check(r.returncode, r.stdout, r.stderr, r"'cut\.rrd' holds no recording \(cut short, or only a blueprint\); "
                                                 r"expected a recording written by the twin")


def _run_twin_run(workdir):
    from twin.cli import main

    code = main(["run", "--path", "step", "--size-mm", "1", "--rrd", str(workdir / "ok.rrd"), "--json"])
    assert code == 0
    return code, None, None
