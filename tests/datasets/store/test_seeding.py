"""The one seeding module reproduces the stream seeds the simulators and the fold loop always used
(hand-computed values), so moving to it changed no simulated recording and no fold."""

import hashlib

from datasets.palpation.generate import recording_seed
from datasets.perforation.generate import demonstration_seed
from datasets.scleral.generate import trial_seed
from datasets.seeding import indexed_seed, named_seed
from pipelines.fold_loop import fold_seed


def test_indexed_seed_is_the_weighted_sum():
    assert indexed_seed(3) == 3 * 1_000_003
    assert indexed_seed(2, (10_007, 4), (31, 5), (1, 2)) == 2 * 1_000_003 + 40_028 + 155 + 2


def test_family_seeds_keep_their_values():
    assert trial_seed(0, "U3", 7) == 3 * 10_007 + 7 * 31
    assert trial_seed(100, "U1", 2, "R") == 100 * 1_000_003 + 10_007 + 62 + 9
    assert demonstration_seed(5, 0) == 5 * 1_000_003 + 7919
    assert recording_seed(1, "O2", "T150", "left", 3) == 1_000_003 + 2 * 100_003 + 150 * 1_009 + 1 * 101 + 3


def test_named_seed_is_sha1_of_seed_and_name():
    digest = hashlib.sha1(b"0:fold2").digest()
    assert named_seed(0, "fold2") == int.from_bytes(digest[:4], "little") % (2**31 - 1)
    assert fold_seed(0, "Dense-BiLSTM/fold2") == fold_seed(0, "fold2") == named_seed(0, "fold2")
    assert named_seed(1, "fold2") != named_seed(0, "fold2")
