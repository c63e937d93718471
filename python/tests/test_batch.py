import os

import numpy as np
import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("safetensors")

import ldf  # noqa: E402
from ldf import batch  # noqa: E402


def write_off(path, v, f):
    with open(path, "w") as h:
        h.write(f"OFF\n{len(v)} {len(f)} 0\n")
        for p in v:
            h.write(" ".join(repr(float(x)) for x in p) + "\n")
        for t in f:
            h.write(f"3 {t[0]} {t[1]} {t[2]}\n")


def test_extract_folder_resumes_and_reports_failures(model, model_path, shapes, tmp_path):
    inp, out = tmp_path / "in", tmp_path / "out"
    inp.mkdir()
    for i, (v, f) in enumerate(shapes[:3]):
        write_off(inp / f"s{i}.off", v, f)
    (inp / "bad.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\nnan 0 0\n3 0 1 2\n")
    s = batch.extract_folder(model_path, inp, out, workers=1, progress=False)
    assert sorted(os.path.basename(p) for p in s.extracted) == ["s0.off", "s1.off", "s2.off"]
    assert [os.path.basename(f.path) for f in s.failed] == ["bad.off"]
    assert s.failed[0].status in (ldf.InvalidMeshError.status, ldf.FormatError.status)
    # Saved features are the library's, to the bit, and match like them.
    direct = model.extract(ldf.Mesh.read(inp / "s0.off"))
    saved = batch.load(out / "s0.safetensors")
    assert np.array_equal(saved.data, direct.data)
    assert np.array_equal(saved.vertices, direct.vertices)
    assert np.array_equal(saved.distances, direct.distances)
    assert saved.diameter == direct.diameter and saved.model_id == model.id
    other = model.extract(ldf.Mesh.read(inp / "s1.off"))
    m1 = ldf.match(direct, other)
    m2 = ldf.match(saved, batch.load(out / "s1.safetensors"))
    assert np.array_equal(m1.target_vertices, m2.target_vertices)
    # A second run skips what is done; a truncated output (a killed writer that did not
    # use the rename) and a stale temporary are redone / ignored.
    raw = (out / "s2.safetensors").read_bytes()
    (out / "s2.safetensors").write_bytes(raw[: len(raw) // 3])
    (out / ".s1.safetensors.tmp-1").write_bytes(b"half")
    s2 = batch.extract_folder(model_path, inp, out, workers=1, progress=False)
    assert sorted(os.path.basename(p) for p in s2.skipped) == ["s0.off", "s1.off"]
    assert [os.path.basename(p) for p in s2.extracted] == ["s2.off"]
    assert np.array_equal(batch.load(out / "s2.safetensors").data,
                          model.extract(ldf.Mesh.read(inp / "s2.off")).data)
    assert "FAILED" in s2.report() and "bad.off" in s2.report()


def test_command_line(model_path, shapes, tmp_path):
    inp, out = tmp_path / "in", tmp_path / "out"
    inp.mkdir()
    write_off(inp / "a.off", *shapes[0])
    listing = tmp_path / "list.txt"
    listing.write_text(f"{inp / 'a.off'}\n")
    assert batch.main([str(model_path), str(listing), str(out), "--list", "--no-progress"]) == 0
    assert batch.is_done(out / "a.safetensors")
