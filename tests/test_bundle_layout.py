"""The bundle's folders (issue 24, item 6): the controller's sources alone in controller/, each
harness in its own folder; a bundle's files keyed by path, a unique base name looking one up."""
from __future__ import annotations

from pathlib import Path

import pytest

from codegen.bundle import BUNDLE_FOLDERS, Bundle, BundleFiles, bundle_folder, bundle_path

GENERATED = Path(__file__).resolve().parents[1] / "generated"


def test_each_file_has_its_folder():
    c = "arm0"
    assert [bundle_folder(n, c) for n in ("arm0.h", "arm0.c", "arm0_kernel.h", "arm0_kernel.c")] == ["controller"] * 4
    assert [bundle_folder(n, c) for n in ("main.c", "sim_kernels.c", "sim_kernels.h")] == ["sim"] * 3
    assert bundle_folder("bench.c", c) == bundle_folder("arm_stub.c", c) == "bench"
    assert bundle_folder("fuzz.c", c) == "fuzz" and bundle_folder("pil_main.c", c) == "pil"
    assert bundle_path("Makefile", c) == "Makefile" and bundle_path("pil.mk", c) == "pil.mk"
    assert bundle_folder("other_kernel.c", c) == ""                    # another controller's: not this one's
    assert set(BUNDLE_FOLDERS) == {"controller", "sim", "bench", "fuzz", "pil"}


def test_files_by_path_and_by_unique_base_name():
    b = Bundle(controller="x", precision="float", files={"controller/x.h": "h", "sim/main.c": "m", "a/t.c": "1",
                                                          "b/t.c": "2"})
    assert isinstance(b.files, BundleFiles) and list(b.files) == ["controller/x.h", "sim/main.c", "a/t.c", "b/t.c"]
    assert b.files["main.c"] == b.files["sim/main.c"] == "m" and "x.h" in b.files
    assert b.files.path("x.h") == "controller/x.h"
    with pytest.raises(KeyError):
        b.files["t.c"]                                                 # two files of that name: ambiguous
    only = b.controller_only()
    assert dict(only.files) == {"x.h": "h"}                            # flat, for a firmware project


@pytest.mark.parametrize("preset,precision", [("paper", "float"), ("pid", "double")])
def test_the_checked_in_controller_folder_holds_the_controller_alone(preset, precision):
    d = GENERATED / preset / precision
    ctrl = "paper_fnnsmc" if preset == "paper" else "paper_pid"
    assert sorted(p.name for p in (d / "controller").iterdir()) == sorted(
        [f"{ctrl}.h", f"{ctrl}.c", f"{ctrl}_kernel.h", f"{ctrl}_kernel.c"])
    top = {p.name for p in d.iterdir() if p.is_file()}
    assert not {n for n in top if n.endswith((".c", ".h"))}, top        # no source at the top
    assert {"Makefile", "verification.json"} <= top
