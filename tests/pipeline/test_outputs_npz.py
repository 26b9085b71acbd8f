"""write_npz: the arrays of run.npz, deflated where they compress, stored where they do not."""

import io
import zipfile

import numpy as np

from twistwalk.pipeline.outputs import write_npz


def _arrays():
    rng = np.random.default_rng(0)
    return {
        "noise": rng.standard_normal((5000, 9)),  # recorded floats: hardly compress
        "flags": np.zeros(40000, dtype=bool),  # compress well
        "steps": np.repeat(np.arange(8), 5000).astype(np.int64),
        "scalar": np.asarray(2e-4),
        "empty": np.zeros(0),
        "view": rng.standard_normal((300, 4))[::2, 1:],  # not contiguous
    }


def test_write_npz_keeps_every_array_and_deflates_only_what_compresses():
    arrays = _arrays()
    buf = io.BytesIO()
    write_npz(buf, arrays)
    with np.load(io.BytesIO(buf.getvalue())) as back:
        assert list(back.files) == list(arrays)
        for name, arr in arrays.items():
            assert back[name].dtype == arr.dtype and back[name].shape == arr.shape, name
            assert back[name].tobytes() == np.ascontiguousarray(arr).tobytes(), name
    with zipfile.ZipFile(io.BytesIO(buf.getvalue())) as zf:
        kinds = {i.filename: i.compress_type for i in zf.infolist()}
    assert kinds["noise.npy"] == zipfile.ZIP_STORED
    assert kinds["flags.npy"] == kinds["steps.npy"] == zipfile.ZIP_DEFLATED


def test_write_npz_members_are_numpys():
    """Each member holds the bytes numpy.savez writes for that array."""
    arrays = _arrays()
    ours, theirs = io.BytesIO(), io.BytesIO()
    write_npz(ours, arrays)
    np.savez(theirs, **arrays)
    with zipfile.ZipFile(ours) as a, zipfile.ZipFile(theirs) as b:
        assert a.namelist() == b.namelist()
        for name in a.namelist():
            assert a.read(name) == b.read(name), name
