"""The discrete HMM of one DoF: ``hmmlearn.hmm.CategoricalHMM``, set up so that it behaves.

What hmmlearn does by default, and what is done here instead:

* ``n_features`` is passed (= the codebook size): otherwise the alphabet is the largest
  symbol seen + 1, and scoring a sequence with a higher symbol raises ``IndexError``.
* ``init_params=""`` and the start, transition and emission probabilities are set here:
  with the default ``"ste"`` hmmlearn silently overwrites a left-to-right start (and says
  so only through ``logging``).
* The start is deterministic: state 0 only; a state stays with probability ``stay``
  (by default 1 − n_states / n_subintervals, the dwell that spreads a sequence evenly over
  the states) or moves to the next one, the last state absorbing; the emissions are the
  symbol frequencies of a segmentation of every sequence into ``n_states`` equal
  consecutive parts (state j emits what sub-intervals j·T/n_states … (j+1)·T/n_states − 1
  hold), plus a pseudo-count of 1 / n_symbols per symbol so that no symbol starts
  impossible in any state (EM can never revive a zero). Random starts land EM in optima
  whose log-likelihoods differ by tens of nats, which would decide the selection.
* ``n_iter`` ≥ 200 with a tight ``tol``: the default ``n_iter = 10`` stops EM early and
  still reports convergence.
* A left-to-right state that no sequence reaches keeps an all-zero transition (and
  emission) row after EM, and ``score()`` then raises; such rows are repaired (self-loop,
  uniform emissions), which leaves every likelihood unchanged since the state is never
  entered.
* hmmlearn's log messages (non-convergence, too few data) are kept with the model rather
  than printed.

Baum–Welch runs hmmlearn's scaled forward-backward passes (the faster ones); ``score`` is
hmmlearn's forward algorithm in log space, which returns −inf for a sequence the model
cannot emit instead of raising.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from hmmlearn.hmm import CategoricalHMM
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_HMMLEARN_LOGGER = "hmmlearn"


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(level=logging.DEBUG)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextmanager
def _collect_hmmlearn_log() -> Iterator[list[str]]:
    """hmmlearn's warnings go into the returned list instead of stderr, for the duration."""
    logger = logging.getLogger(_HMMLEARN_LOGGER)
    handler = _Collect()
    old_propagate = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)
        logger.propagate = old_propagate


@dataclass(frozen=True, eq=False)
class SymbolHMM:
    """A discrete HMM over symbols ``0 .. n_symbols − 1`` (fitted, or given by its parameters).

    startprob : array, shape (n_states,)
    transmat : array, shape (n_states, n_states)
        Row i: the distribution of the next state given state i.
    emissionprob : array, shape (n_states, n_symbols)
    n_iter : int
        Baum–Welch iterations run (0 if built from parameters).
    converged : bool
        The last iteration improved the log-likelihood by less than ``tol``.
    repaired_states : tuple of int
        States whose rows were all zero after EM and were repaired.
    log_messages : tuple of str
        What hmmlearn logged while fitting.
    """

    model: CategoricalHMM
    n_iter: int = 0
    converged: bool = True
    repaired_states: tuple[int, ...] = ()
    log_messages: tuple[str, ...] = ()

    @property
    def startprob(self) -> FloatArray:
        return np.asarray(self.model.startprob_, dtype=np.float64)

    @property
    def transmat(self) -> FloatArray:
        return np.asarray(self.model.transmat_, dtype=np.float64)

    @property
    def emissionprob(self) -> FloatArray:
        return np.asarray(self.model.emissionprob_, dtype=np.float64)

    @property
    def n_states(self) -> int:
        return int(self.model.n_components)

    @property
    def n_symbols(self) -> int:
        return int(self.model.n_features)

    @classmethod
    def from_parameters(cls, startprob: FloatArray, transmat: FloatArray,
                        emissionprob: FloatArray) -> SymbolHMM:
        """A model with the given probabilities (rows must sum to 1)."""
        emissionprob = np.asarray(emissionprob, dtype=np.float64)
        model = _new_model(emissionprob.shape[0], emissionprob.shape[1], n_iter=1, tol=1.0)
        model.startprob_ = np.asarray(startprob, dtype=np.float64)
        model.transmat_ = np.asarray(transmat, dtype=np.float64)
        model.emissionprob_ = emissionprob
        model._check()
        return cls(model=model)

    def score(self, symbols: IntArray) -> float:
        """Log-likelihood [nats] of one symbol sequence, shape (T,), under the model."""
        seq = np.asarray(symbols, dtype=np.int64).reshape(-1, 1)
        if seq.size and (seq.min() < 0 or seq.max() >= self.n_symbols):
            raise ValueError(f"symbols must lie in [0, {self.n_symbols}), got "
                             f"[{seq.min()}, {seq.max()}]")
        # the log-space forward pass: a sequence the model cannot emit (a symbol no state
        # emits) scores -inf there, where the scaled pass raises on the underflow
        self.model.implementation = "log"
        with _collect_hmmlearn_log(), np.errstate(divide="ignore"):
            return float(self.model.score(seq))


def _new_model(n_states: int, n_symbols: int, *, n_iter: int, tol: float) -> CategoricalHMM:
    return CategoricalHMM(n_components=n_states, n_features=n_symbols, init_params="",
                          params="ste", n_iter=n_iter, tol=tol, implementation="scaling")


def initial_parameters(sequences: IntArray, n_symbols: int, *, n_states: int, topology: str,
                       stay: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The deterministic EM start described in the module docstring.

    Parameters
    ----------
    sequences : array of int, shape (n_sequences, T)
    n_symbols, n_states : int
    topology : ``left-right`` or ``ergodic``
    stay : float
        Initial self-transition probability.

    Returns
    -------
    startprob : shape (n_states,); transmat : shape (n_states, n_states);
    emissionprob : shape (n_states, n_symbols)
    """
    seqs = np.asarray(sequences, dtype=np.int64)
    t_len = seqs.shape[1]
    if topology == "left-right":
        startprob = np.zeros(n_states)
        startprob[0] = 1.0
        transmat = np.diag(np.full(n_states, stay)) + np.diag(np.full(n_states - 1, 1.0 - stay), 1)
        transmat[-1, -1] = 1.0
    elif topology == "ergodic":
        startprob = np.full(n_states, 1.0 / n_states)
        transmat = np.full((n_states, n_states), (1.0 - stay) / (n_states - 1))
        np.fill_diagonal(transmat, stay)
    else:
        raise ValueError(f"topology must be 'left-right' or 'ergodic', got {topology!r}")
    state_of_step = (np.arange(t_len) * n_states) // t_len                # (T,)
    counts = np.zeros((n_states, n_symbols))
    np.add.at(counts, (np.broadcast_to(state_of_step, seqs.shape), seqs), 1.0)
    counts += 1.0 / n_symbols
    emissionprob = counts / counts.sum(axis=1, keepdims=True)
    return startprob, transmat, emissionprob


def fit_hmm(sequences: IntArray, n_symbols: int, *, n_states: int, topology: str, stay: float,
            n_iter: int, tol: float) -> SymbolHMM:
    """Baum–Welch on ``sequences``, shape (n_sequences, T), from ``initial_parameters``.

    Deterministic: no random number is drawn.
    """
    seqs = np.asarray(sequences, dtype=np.int64)
    if seqs.ndim != 2 or seqs.shape[0] < 1 or seqs.shape[1] < 1:
        raise ValueError(f"sequences must have shape (n_sequences, T), got {seqs.shape}")
    if seqs.min() < 0 or seqs.max() >= n_symbols:
        raise ValueError(f"symbols must lie in [0, {n_symbols}), got [{seqs.min()}, {seqs.max()}]")
    start, trans, emis = initial_parameters(seqs, n_symbols, n_states=n_states,
                                            topology=topology, stay=stay)
    model = _new_model(n_states, n_symbols, n_iter=n_iter, tol=tol)
    model.startprob_, model.transmat_, model.emissionprob_ = start, trans, emis
    with _collect_hmmlearn_log() as messages:
        model.fit(seqs.reshape(-1, 1), lengths=[seqs.shape[1]] * seqs.shape[0])
    repaired = []
    transmat = np.array(model.transmat_, dtype=np.float64)
    emission = np.array(model.emissionprob_, dtype=np.float64)
    for i in range(n_states):
        if transmat[i].sum() == 0.0:
            transmat[i, i] = 1.0
            repaired.append(i)
        if emission[i].sum() == 0.0:
            emission[i] = 1.0 / n_symbols
            if i not in repaired:
                repaired.append(i)
    model.transmat_, model.emissionprob_ = transmat, emission
    monitor = model.monitor_
    history = list(monitor.history)
    converged = len(history) >= 2 and history[-1] - history[-2] < tol
    return SymbolHMM(model=model, n_iter=int(monitor.iter), converged=bool(converged),
                     repaired_states=tuple(sorted(repaired)),
                     log_messages=tuple(dict.fromkeys(messages)))
