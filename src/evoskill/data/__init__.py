"""Datasets: folders of recordings (``dataset.toml`` + tables) and built-in simulated data."""

from evoskill.data.loader import load_dataset
from evoskill.data.model import Dataset, Recording
from evoskill.data.writer import write_dataset

__all__ = ["Dataset", "Recording", "load_dataset", "write_dataset"]
