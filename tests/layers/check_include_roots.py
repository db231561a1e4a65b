#!/usr/bin/env python3
"""The build enforces the layers (docs/design.md section 2): every library's include root shows
only its own directory, so a source sees "runtime/..." only when it links armpc_runtime.

For each layer this compiles (syntax only) one-line probes with the exact command the build uses
for one of the layer's own sources (from compile_commands.json, so the probe cannot be given
flags the layer does not have):
  - a header of the layer itself, which must compile: the flags do find the layer's own headers
    and the headers of what it links (the probe is sound);
  - a header of every layer above it, which must fail, and fail because the header is not found.
A wrong-way include that compiled (a library exporting a wider root, a source linking a library
it should not) fails this check, naming the layer and the header.

usage: check_include_roots.py <build dir> <source dir>
"""
import json
import os
import shlex
import subprocess
import sys
import tempfile

# (layer, a source of it whose compile command speaks for it, its own header, headers of layers
# above it). service/wire has no C++ source of its own: the monitor's page links armpc_wire alone
# and so sees what wire's headers see.
LAYERS = [
    ("armpc_core", "service/core/model/", "core/common.hpp",
     ["config/config_error.hpp", "wire/messages.hpp", "dds/entity.hpp", "runtime/loop_runtime.hpp"]),
    ("armpc_config", "service/config/", "config/loop_config.hpp",
     ["wire/messages.hpp", "dds/entity.hpp", "runtime/loop_runtime.hpp"]),
    ("armpc_dds", "service/dds/", "dds/sample_endpoints.hpp", ["runtime/loop_runtime.hpp"]),
    ("armpc_runtime", "service/runtime/", "runtime/loop_runtime.hpp", []),
    ("armpc_monitor_page (links armpc_wire)", "clients/monitor/page.cpp", "wire/messages.hpp",
     ["dds/entity.hpp", "runtime/loop_runtime.hpp"]),
    ("armpc-monitor", "clients/monitor/monitor.cpp", "dds/sample_endpoints.hpp", ["runtime/loop_runtime.hpp"]),
    ("armpc-plant", "clients/plant/plant.cpp", "dds/sample_endpoints.hpp", ["runtime/loop_runtime.hpp"]),
    ("armpc_plant_faults", "clients/plant/fault_injector.cpp", "core/common.hpp",
     ["config/config_error.hpp", "dds/entity.hpp", "runtime/loop_runtime.hpp"]),
    ("armpc-supervisor", "clients/supervisor/supervisor.cpp", "dds/sample_endpoints.hpp",
     ["runtime/loop_runtime.hpp"]),
    ("armpc (offline tool)", "clients/armpc/", "config/loop_config.hpp",
     ["wire/messages.hpp", "dds/entity.hpp", "runtime/loop_runtime.hpp"]),
    ("armpc_python", "clients/python/src/", "config/loop_config.hpp",
     ["wire/messages.hpp", "dds/entity.hpp", "runtime/loop_runtime.hpp"]),
]


def probe_command(entry, probe):
    """The entry's compile command with its source and object replaced by a syntax-only probe."""
    args = entry["arguments"] if "arguments" in entry else shlex.split(entry["command"])
    if os.path.basename(args[0]) == "ccache":
        args = args[1:]
    out = []
    skip = False
    for a in args:
        if skip:
            skip = False
            continue
        if a in ("-o", "-c"):
            skip = True
            continue
        if a == entry["file"]:
            continue
        out.append(a)
    return out + ["-fsyntax-only", "-x", "c++", probe]


def compile_probe(entry, header, work):
    probe = os.path.join(work, "probe.cpp")
    with open(probe, "w") as f:
        f.write('#include "%s"\n' % header)
    r = subprocess.run(probe_command(entry, probe), cwd=entry["directory"], capture_output=True, text=True)
    return r.returncode, r.stdout + r.stderr


def main():
    build, source = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    with open(os.path.join(build, "compile_commands.json")) as f:
        entries = json.load(f)
    failures = []
    with tempfile.TemporaryDirectory(prefix="armpc-layers-") as work:
        for layer, where, own, above in LAYERS:
            prefix = os.path.join(source, where)
            entry = next((e for e in entries if e["file"].startswith(prefix) and e["file"].endswith(".cpp")), None)
            if entry is None:
                failures.append("%s: no compile command for a source under %s in %s/compile_commands.json"
                                % (layer, where, build))
                continue
            rc, log = compile_probe(entry, own, work)
            if rc != 0:
                failures.append("%s: its own header %s does not compile with its flags:\n%s" % (layer, own, log))
                continue
            print("%-40s sees %-28s (compiles)" % (layer, own), flush=True)
            for header in above:
                if not os.path.exists(os.path.join(source, "service", header)):
                    failures.append("%s: probe header service/%s does not exist" % (layer, header))
                    continue
                rc, log = compile_probe(entry, header, work)
                not_found = ("%s: No such file or directory" % header) in log or ("'%s' file not found" % header) in log
                if rc == 0:
                    failures.append("%s: #include \"%s\" compiles: the layer sees a layer above it" % (layer, header))
                elif not not_found:
                    failures.append("%s: #include \"%s\" fails, but not as a header not found:\n%s" % (layer, header, log))
                else:
                    first = next(line for line in log.splitlines() if header in line)
                    print("%-40s not %-28s (%s)" % (layer, header, first.split("error: ", 1)[-1]), flush=True)
    for f in failures:
        print("FAILED " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
