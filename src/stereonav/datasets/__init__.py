"""The demonstration dataset: on-disk schema, atomic writer, lazy reader, validation, PyTorch Dataset.

Heavy imports (torch, h5py) stay in the submodules; import what you need from them, e.g.
``from stereonav.datasets.torch_dataset import DemoDataset``.
"""

from stereonav.datasets.schema import FORMAT_VERSION, TRAINING_KEYS, split_of

__all__ = ["FORMAT_VERSION", "TRAINING_KEYS", "split_of"]
