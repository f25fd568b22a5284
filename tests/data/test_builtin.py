import numpy as np
import pytest

from evoskill.data import load_dataset
from evoskill.data.builtin import builtin_names, shipped_path
from evoskill.errors import DatasetError


def test_the_registry_lists_every_built_in_dataset():
    assert builtin_names() == ["robonaut", "wiping-circular", "mocap6"]


@pytest.mark.parametrize(
    ("name", "recordings", "groups", "channels", "labels"),
    [("wiping-circular", 4, 7, 26, {1, 2, 3}), ("mocap6", 6, 6, 12, set(range(1, 13)))],
)
def test_the_shipped_real_datasets_load_with_their_labels(name, recordings, groups, channels, labels):
    data = load_dataset(f"builtin:{name}")
    assert data.name == name
    assert len(data.recordings) == recordings and len(data.groups) == groups
    assert sum(len(c) for c in data.groups.values()) == channels
    assert set(np.concatenate([r.labels for r in data.recordings]).tolist()) == labels
    folder = shipped_path(name)
    assert (folder / "LICENSE").is_file() and "Source" in (folder / "README.md").read_text()


def test_a_shipped_dataset_loads_the_same_from_its_folder():
    by_name = load_dataset("builtin:wiping-circular")
    by_folder = load_dataset(shipped_path("wiping-circular"))
    assert [r.name for r in by_name.recordings] == [r.name for r in by_folder.recordings]
    assert all(np.array_equal(a, b) for a, b in zip(by_name.arrays(), by_folder.arrays()))


def test_an_unknown_built_in_name_suggests_the_nearest():
    with pytest.raises(DatasetError, match=r"unknown built-in dataset 'builtin:moca6'; did you mean 'mocap6'"):
        load_dataset("builtin:moca6")
