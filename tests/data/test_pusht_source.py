"""PushTZarr: the shared folder and the standard demonstration store."""

import pytest

from lerobot_tcfmp.data.pusht_source import PUSHT_DIR_ENV_VAR, STANDARD_ZARR_NAME, PushTZarr, pusht_data_dir, repo_root


@pytest.fixture(scope="module")
def source():
    return PushTZarr()


def test_default_data_dir_is_shared_folder(monkeypatch):
    monkeypatch.delenv(PUSHT_DIR_ENV_VAR, raising=False)
    assert pusht_data_dir() == (repo_root().parent / "shared" / "data" / "pusht").resolve()
    assert (pusht_data_dir() / STANDARD_ZARR_NAME).is_dir()


def test_source_reads_the_standard_set(source):
    assert source.num_episodes == 206
    assert source.num_frames == 25650
    assert source.image_shape == (96, 96, 3)
    lengths = source.episode_lengths
    assert lengths.min() == 49 and lengths.max() == 246 and lengths.sum() == 25650
