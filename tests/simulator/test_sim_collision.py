import numpy as np

from simulator.collision import boxes_overlap, new_contacts


def test_oriented_boxes():
    # two 4x2 boxes 3.9 m apart along x overlap; rotated 90 deg they do not
    ov = boxes_overlap(np.array([0.0, 3.9]), np.zeros(2), np.zeros(2), np.full(2, 4.0),
                       np.full(2, 2.0))
    assert ov[0, 1]
    ov = boxes_overlap(np.array([0.0, 3.9]), np.zeros(2), np.array([0.0, np.pi / 2]),
                       np.full(2, 4.0), np.full(2, 2.0))
    assert not ov[0, 1]
    # diagonal corner case: rotated 45 deg, close but separated by the SAT axis
    ov = boxes_overlap(np.array([0.0, 3.5]), np.array([0.0, 2.5]), np.array([0.0, np.pi / 4]),
                       np.full(2, 4.0), np.full(2, 2.0))
    assert not ov[0, 1]


def test_reported_once():
    x, y = np.array([0.0, 3.0, 50.0]), np.zeros(3)
    z = np.zeros(3)
    contact = np.zeros((3, 3), bool)
    args = (x, y, z, np.full(3, 4.0), np.full(3, 2.0), contact)
    assert new_contacts(*args).tolist() == [[0, 1]]
    assert new_contacts(*args).shape == (0, 2)
