import itertools

import numpy as np
import pytest
import torch

from bayes_casnsc.dictionary.sparse_coding import (
    DictionaryConfig,
    SparseDictionary,
    nonnegative_lasso,
)

G = 16


def parts():
    out = []
    for k in range(4):
        d = np.zeros(3 * G)
        cells = np.arange(4 * k, 4 * k + 4)
        ang = k * np.pi / 2
        d[cells], d[G + cells], d[2 * G + cells] = np.cos(ang), np.sin(ang), 1.0
        out.append(d)
    return np.array(out)


def pair_data():
    P = parts()
    rows = [P[a] + P[b] for a, b in itertools.combinations(range(4), 2) for _ in range(5)]
    return torch.tensor(np.array(rows)), P


def test_recovers_parts_from_combinations():
    Z, P = pair_data()
    m = SparseDictionary(DictionaryConfig(n_atoms=4, lam=0.5, seed=0)).fit(Z)
    D = m.atoms_.numpy()
    cos = (D / np.linalg.norm(D, axis=1, keepdims=True)) @ (P / np.linalg.norm(P, axis=1, keepdims=True)).T
    # every true part is matched by exactly one atom
    assert np.all(cos.max(axis=0) > 0.99)
    assert sorted(cos.argmax(axis=0).tolist()) == [0, 1, 2, 3]
    assert m.converged_


def test_constraints_hold_and_objective_decreases():
    Z, _ = pair_data()
    m = SparseDictionary(DictionaryConfig(n_atoms=6, lam=0.5, seed=1)).fit(Z)
    D, S = m.atoms_, m.codes_
    assert (S >= 0).all()
    assert (D[:, 2 * G:] >= -1e-12).all()
    assert (D.norm(dim=1) <= 1 + 1e-9).all()
    assert (D[:, :2 * G] < 0).any()  # velocity parts may be negative (semi-nonnegative)
    obj = np.array(m.objective_)
    assert obj[-1] < obj[0]


def test_deterministic_given_seed():
    Z, _ = pair_data()
    a = SparseDictionary(DictionaryConfig(n_atoms=4, seed=3)).fit(Z).atoms_
    b = SparseDictionary(DictionaryConfig(n_atoms=4, seed=3)).fit(Z).atoms_
    assert torch.equal(a, b)


def test_nonnegative_lasso_matches_closed_form_single_atom():
    # one unit atom d: min |z - s d|^2 + lam s, s >= 0  =>  s = max(0, z.d - lam / 2)
    d = torch.tensor([[0.6, 0.8]], dtype=torch.float64)
    Z = torch.tensor([[3.0, 4.0], [-1.0, 0.0]], dtype=torch.float64)
    S = nonnegative_lasso(Z, d, lam=1.0, n_iter=200)
    np.testing.assert_allclose(S.numpy().ravel(), [5.0 - 0.5, 0.0], atol=1e-8)


def test_input_errors():
    with pytest.raises(ValueError, match="n_atoms"):
        DictionaryConfig(n_atoms=0)
    with pytest.raises(TypeError):
        SparseDictionary().fit(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        SparseDictionary(DictionaryConfig(n_atoms=1)).fit(torch.full((3, 3), float("nan")))
    with pytest.raises(ValueError, match="exceeds"):
        SparseDictionary(DictionaryConfig(n_atoms=5)).fit(torch.ones(3, 6, dtype=torch.float64))
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseDictionary().transform(torch.ones(2, 6))
