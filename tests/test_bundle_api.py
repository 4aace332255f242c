"""Types and API of the generated C (issue 24, item 5): the status enum, fixed-width integers in the
API structs, ``t`` checked only when the step reads it, a meaning and unit for every parameter of
every bundle preset, the symbol prefix, and the header's reason for no terminate function."""
from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from codegen.bundle import bundle_sources
from fnnsmc_cg.export import BUNDLE_PRESETS, build_bundle, preset_controller
from fnnsmc_cg.scenarios import get_scenario
from symbolic.errors import ConfigError

CC = shutil.which("gcc") or shutil.which("cc")


def _bundle(c, **kw):
    sc = get_scenario("nominal")
    return bundle_sources(c, sc.plant(), sc.reference_function(), sc.disturbance_function(), q0=sc.q0,
                          qdot0=sc.qdot0, duration=0.1, n_sub=1, precision="float", **kw)


def _api_structs(header: str, ctrl: str) -> str:
    """The text of the typedef'd API structs of a header."""
    return "\n".join(m.group(0) for m in re.finditer(r"typedef struct \{.*?\} " + ctrl + r"_\w+;", header, re.S))


@pytest.mark.slow
@pytest.mark.parametrize("preset", sorted(BUNDLE_PRESETS))
def test_status_enum_fixed_width_types_and_meanings(preset):
    b = build_bundle(preset, "float")
    c = preset_controller(preset)
    h = b.files[f"{c.name}.h"]
    U = c.name.upper()
    enum = re.search(r"typedef enum \{(.*?)\} " + c.name + r"_status;", h, re.S).group(1)
    values = dict(re.findall(rf"({U}_\w+) = (\d+)", enum))
    assert values == {f"{U}_OK": "0", f"{U}_ERR_INPUT": "1", f"{U}_ERR_OUTPUT": "2", f"{U}_ERR_KERNEL": "3",
                      f"{U}_ERR_PARAM": "4", f"{U}_ERR_STATE": "5", f"{U}_ERR_BUSY": "6"}
    assert f"{c.name}_status {c.name}_step(" in h and f"#define {U}_OK" not in h
    structs = _api_structs(h, c.name)
    assert structs.count("typedef struct") == 5                      # params, in, state, out, param_bank
    # only the real type and uint32_t: one layout on the host and a 32-bit target
    fields = re.findall(r"^\s+((?:volatile )?[\w ]+?)\s+\w+(?:\[[^\]]*\])?(?:\[[^\]]*\])?;", structs, re.M)
    assert fields and set(fields) <= {f"{c.name}_real", "uint32_t", "volatile uint32_t", f"{c.name}_params"}, \
        set(fields)
    assert "long" not in structs and "unsigned" not in structs
    # every parameter group has a meaning and a unit (no UNDOCUMENTED left)
    assert not c.missing_meanings()
    assert all(m[0] and m[1] for m in c.param_meanings.values()), {k: v for k, v in c.param_meanings.items()
                                                                    if not (v[0] and v[1])}
    for line in re.findall(r"^    \w+_real \w+(?:\[\d+\])?;  /\* (.*)$", h, re.M):
        if not line.startswith("fail-safe"):
            assert re.match(r".+?: .+ \[.+\]; valid", line), line
    assert "No terminate function" in h


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="needs a C compiler")
def test_t_is_checked_only_when_the_step_reads_it(tmp_path):
    c = preset_controller("pid")
    b = _bundle(c)
    assert "not read by this controller, not checked" in b.files[f"{c.name}.h"]
    # the mutation: a step whose torque reads t (tau + 0 t): t is checked again
    f = c.step
    ins = f.sx_in()
    tau, xn, log = f.call(ins)
    step_t = ca.Function(f.name(), ins, [tau + 0.5 * ins[0], xn, log], f.name_in(), f.name_out())
    bt = _bundle(dataclasses.replace(c, step=step_t))
    assert "not read by this controller" not in bt.files[f"{c.name}.h"]
    assert "in->t * 0" in bt.files[f"{c.name}.c"] and "in->t * 0" not in b.files[f"{c.name}.c"]
    for tag, bundle in (("no_t", b), ("t", bt)):
        d = tmp_path / tag
        bundle.write(d)
        (d / "t.c").write_text(f"""#include <math.h>
#include <stdio.h>
#include <string.h>
#include "{c.name}.h"
int main(void) {{
    {c.name}_params p; {c.name}_state st; {c.name}_in in; {c.name}_out out;
    memset(&in, 0, sizeof in);
    {c.name}_params_default(&p);
    {c.name}_init(&st);
    in.t = NAN;
    printf("%d\\n", (int){c.name}_step(&p, &in, &st, &out));
    return 0;
}}
""")
        subprocess.run([CC, "-std=c99", "-O1", "-Icontroller", "t.c", f"controller/{c.name}.c",
                        f"controller/{c.name}_kernel.c", "-o", "t", "-lm"], cwd=d,
                       check=True, capture_output=True)
        out = subprocess.run(["./t"], cwd=d, check=True, capture_output=True, text=True).stdout.strip()
        assert out == ("0" if tag == "no_t" else "1"), tag


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="needs a C compiler")
def test_prefix_renames_the_api_and_the_files(tmp_path):
    c = preset_controller("paper")
    b = _bundle(c, prefix="arm_ctl")
    assert {"controller/arm_ctl.h", "controller/arm_ctl.c", "controller/arm_ctl_kernel.c",
            "controller/arm_ctl_kernel.h"} <= set(b.files)
    assert not any(c.name in text for name, text in b.files.items() if name.startswith("controller/arm_ctl"))
    h = b.files["arm_ctl.h"]
    assert "arm_ctl_status arm_ctl_step(const arm_ctl_params *params" in h and "ARM_CTL_N_STATE" in h
    b.write(tmp_path)
    subprocess.run([CC, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-c", "arm_ctl.c", "arm_ctl_kernel.c"],
                   cwd=tmp_path / "controller", check=True, capture_output=True)
    # the same numbers as the unprefixed kernel
    k0, k1 = _bundle(c).files[f"{c.name}_kernel.c"], b.files["arm_ctl_kernel.c"]
    assert k1 == k0.replace(c.name, "arm_ctl").replace(c.name.upper(), "ARM_CTL")
    with pytest.raises(ConfigError, match="prefix"):
        _bundle(c, prefix="9bad")
    assert np.array_equal(c.p0, preset_controller("paper").p0)


def test_banner_names_versions_and_input_digests_and_every_file_has_an_spdx_line():
    import casadi
    from codegen.bundle import toolkit_version
    c = preset_controller("paper")
    b = _bundle(c, origin="test")
    h = b.files[f"{c.name}.h"]
    first = h.split("\n", 1)[0]
    assert f"fnnsmc-cg {toolkit_version()} (test)" in first and f"CasADi {casadi.__version__}" in first
    digests = dict(re.findall(r"(model|controller|parameters) ([0-9a-f]{16})", first))
    assert set(digests) == {"model", "controller", "parameters"}
    for name, text in b.files.items():
        lines = text.split("\n")[:2]
        assert any("SPDX-License-Identifier: MIT" in ln for ln in lines), name
        if not name.endswith(("_kernel.c", "_kernel.h")) and not name.startswith("sim/sim_kernels"):
            assert digests["controller"] in lines[0], name                      # the banner on every file we render
    # the digests follow their inputs: another default parameter changes "parameters" only
    p0 = c.p0.copy()
    p0[c.param_index("Kp[0]")] *= 2
    other = dict(re.findall(r"(model|controller|parameters) ([0-9a-f]{16})",
                            _bundle(dataclasses.replace(c, p0=p0), origin="test").files[f"{c.name}.h"]))
    assert other["parameters"] != digests["parameters"]
    assert (other["model"], other["controller"]) == (digests["model"], digests["controller"])
    # and another gain baked in the expressions changes "controller"
    pid = _bundle(preset_controller("pid")).files
    assert re.search(r"controller ([0-9a-f]{16})", pid["paper_pid.h"]).group(1) != digests["controller"]


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="needs a C compiler")
def test_the_controller_alone_builds(tmp_path):
    b = _bundle(preset_controller("paper"))
    only = b.controller_only()
    assert sorted(only.files) == sorted(["paper_fnnsmc.h", "paper_fnnsmc.c", "paper_fnnsmc_kernel.h",
                                          "paper_fnnsmc_kernel.c"])
    only.write(tmp_path)
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-c", "paper_fnnsmc.c",
                    "paper_fnnsmc_kernel.c"], cwd=tmp_path, check=True, capture_output=True)
