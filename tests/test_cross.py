"""Cortex-M4F cross build of the checked-in bundles (skipped without arm-none-eabi-gcc).

Install the toolchain with ``make -C generated/paper/float arm-toolchain`` or
``python -m codegen.cross --install generated/paper/float`` (apt-get, as root).  The build of
one bundle takes about a second, so it is part of the default run when the toolchain is there.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from codegen.cross import arm_toolchain_available, cross_build
from fnnsmc_cg.export import CHECKED_IN, preset_controller
from symbolic.errors import CompilerError, ConfigError

GENERATED = Path(__file__).resolve().parents[1] / "generated"

needs_arm = pytest.mark.skipif(
    not arm_toolchain_available() or shutil.which("make") is None,
    reason="arm-none-eabi-gcc not found: install it with `make -C generated/paper/float arm-toolchain` "
           "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi, as root)")


def test_missing_toolchain_is_a_clear_compiler_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # nothing on PATH
    with pytest.raises(CompilerError, match="arm-none-eabi-gcc: not found on PATH; install it with `make -C"):
        cross_build(GENERATED / "pid" / "float", tmp_path)


def test_not_a_bundle(tmp_path):
    with pytest.raises(ConfigError, match="bundle_dir: expected a bundle directory"):
        cross_build(tmp_path)


@pytest.mark.cross
@needs_arm
@pytest.mark.parametrize("preset,precision", CHECKED_IN, ids=[f"{p}-{r}" for p, r in CHECKED_IN])
@pytest.mark.slow
def test_cortex_m4f_build(preset, precision, tmp_path):
    ctrl = preset_controller(preset).name
    rep = cross_build(GENERATED / preset / precision, tmp_path)
    for obj in (f"{ctrl}.o", f"{ctrl}_kernel.o"):
        row = rep.sizes[obj]
        assert row.text > 0
        assert row.data == 0 and row.bss == 0, (obj, row)  # no mutable static state on the target either
        soft_double = [s for s in rep.undefined[obj] if s.startswith("__aeabi_d")]
        if precision == "float":
            # single precision all the way: the FPv4-SP unit does it, no soft-double helper is called
            assert not soft_double, (obj, soft_double)
    if precision == "double" and preset == "paper":  # the check above can fail: double needs the helpers
        assert any(s.startswith("__aeabi_d") for s in rep.undefined[f"{ctrl}_kernel.o"])
    assert rep.sizes[f"{ctrl}.elf"].text > rep.sizes[f"{ctrl}_kernel.o"].text
    assert rep.stack[f"{ctrl}_init"] >= 0 and rep.stack[f"{ctrl}_step"] > 0
    # the step's own frames must fit a small MCU stack comfortably
    assert 0 < rep.step_stack < 4096, rep.step_stack
    # both kernels the step calls are counted (the larger frame): the step, and the state range check
    assert f"{ctrl}_kernel_state_check" in rep.stack
    assert rep.step_stack == rep.stack[f"{ctrl}_step"] + max(rep.stack[f"{ctrl}_kernel"],
                                                             rep.stack[f"{ctrl}_kernel_state_check"])


def test_readme_row_of_a_report():
    from codegen.cross import CrossReport, SizeRow, readme_row
    rep = CrossReport(sizes={"c.o": SizeRow(10, 1, 2), "c_kernel.o": SizeRow(20, 0, 3), "c.elf": SizeRow(100, 4, 5)},
                      stack={"c_step": 16, "c_kernel": 48}, undefined={}, step_stack=64)
    assert readme_row("p/float", rep, "c") == "| p/float | 10 | 20 | 6 | 100 / 4 / 5 | 16 + 48 = 64 |"
