"""Echo state network used as a feature map of sensor windows (paper, Methods, "Neural reservoir").

``h_l = tanh(W_i u_l + W_r h_{l-1})`` with ``h_0 = 0`` at every window, and the window's
feature ``s = mean_l h_l**2``. ``W_i`` and ``W_r`` are uniform in [-1, 1], ``W_r`` is kept
with probability ``density`` and rescaled to the given spectral radius. Each seed draws its
own reservoir from its own random state; the batch axis leads every array.

The recurrence is one jitted function for the whole batch (a ``lax.scan`` over samples
inside a ``lax.map`` over seeds), not a Python loop over seeds and samples.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from threadpoolctl import threadpool_limits

from agent.spectral_radius import spectral_radius


def _random_states(random_state: int | Sequence[int]) -> list[int]:
    if isinstance(random_state, (int, np.integer)):
        return [int(random_state)]
    return [int(s) for s in random_state]


class EchoStateReservoir:
    """Fixed random reservoir, one per seed, mapping windows to features.

    Parameters
    ----------
    n_neurons : reservoir size N_n (paper: 400).
    spectral_radius : largest eigenvalue magnitude of W_r after rescaling (paper: 0.9).
    density : fraction of non-zero entries of W_r (paper: 0.1).
    random_state : one integer seed per batch row (an int means a batch of one).

    ``fit(windows)`` draws ``input_weights_`` ``(B, N_n, N_s)`` and ``recurrent_weights_``
    ``(B, N_n, N_n)``; windows are standardised, dimensionless ``(B, W, N_l, N_s)``.
    ``transform(windows)`` returns the features ``(B, W, N_n)``.
    """

    def __init__(
        self,
        n_neurons: int = 400,
        spectral_radius: float = 0.9,
        density: float = 0.1,
        random_state: int | Sequence[int] = 0,
    ):
        self.n_neurons = n_neurons
        self.spectral_radius = spectral_radius
        self.density = density
        self.random_state = random_state

    def fit(self, windows: np.ndarray) -> EchoStateReservoir:
        windows = np.asarray(windows)
        seeds = _random_states(self.random_state)
        if windows.ndim != 4 or windows.shape[0] != len(seeds):
            raise ValueError(
                f"EchoStateReservoir.fit: expected windows (B={len(seeds)}, W, N_l, N_s) "
                f"matching random_state, got {windows.shape}"
            )
        n_sensors = windows.shape[3]
        # float32 from the start: each seed's float64 draw is rounded as it is copied in,
        # without a (B, N, N) float64 stack (41 MB at 32 seeds) to convert afterwards
        self.input_weights_ = np.empty((len(seeds), self.n_neurons, n_sensors), np.float32)
        self.recurrent_weights_ = np.empty((len(seeds), self.n_neurons, self.n_neurons), np.float32)
        # one BLAS thread: on 2 shared cores, OpenBLAS threads spinning against other
        # processes made each 400 x 400 eigenvalue problem 50x slower
        with threadpool_limits(limits=1):
            for b, seed in enumerate(seeds):
                self.input_weights_[b], self.recurrent_weights_[b] = self._draw(seed, n_sensors)
        self.n_sensors_ = n_sensors
        return self

    def _draw(self, seed: int, n_sensors: int) -> tuple[np.ndarray, np.ndarray]:
        """W_i and W_r of one seed, W_r rescaled to the spectral radius."""
        rng = np.random.default_rng(seed)
        w_in = rng.uniform(-1.0, 1.0, (self.n_neurons, n_sensors))
        w_rec = rng.uniform(-1.0, 1.0, (self.n_neurons, self.n_neurons))
        w_rec *= rng.random((self.n_neurons, self.n_neurons)) < self.density
        radius = spectral_radius(w_rec)  # numpy's eigenvalues, computed once per matrix (agent/spectral_radius.py)
        if radius == 0.0:
            raise ValueError(
                f"EchoStateReservoir.fit: seed {seed} drew a nilpotent W_r (density {self.density} "
                f"is too low for {self.n_neurons} neurons); raise encoder.density"
            )
        return w_in, w_rec * (self.spectral_radius / radius)

    def states(self, windows: np.ndarray, initial_state: np.ndarray | None = None) -> np.ndarray:
        """Reservoir trajectories ``(B, W, N_l, N_n)``, from ``initial_state`` ``(B, W, N_n)`` (default 0)."""
        windows = self._check(windows, "states")
        if initial_state is None:
            initial_state = np.zeros(windows.shape[:2] + (self.n_neurons,), np.float32)
        return np.asarray(
            _trajectory(windows, np.asarray(initial_state, np.float32), self.input_weights_, self.recurrent_weights_)
        )

    def transform(self, windows: np.ndarray) -> np.ndarray:
        windows = self._check(windows, "transform")
        return np.asarray(_features(windows, self.input_weights_, self.recurrent_weights_))

    def fit_transform(self, windows: np.ndarray) -> np.ndarray:
        return self.fit(windows).transform(windows)

    def _check(self, windows: np.ndarray, where: str) -> np.ndarray:
        windows = np.asarray(windows, np.float32)
        expected = (self.input_weights_.shape[0], self.n_sensors_)
        if windows.ndim != 4 or (windows.shape[0], windows.shape[3]) != expected:
            raise ValueError(
                f"EchoStateReservoir.{where}: expected windows (B={expected[0]}, W, N_l, "
                f"N_s={expected[1]}), got {windows.shape}"
            )
        return windows


def _step(input_weights, recurrent_weights, state, sample):
    import jax.numpy as jnp

    drive = jnp.einsum("bws,bns->bwn", sample, input_weights)
    return jnp.tanh(drive + jnp.einsum("bwm,bnm->bwn", state, recurrent_weights))


def dense_features(windows, input_weights, recurrent_weights):
    """Features ``(B, W, N)`` of windows ``(B, W, N_l, N_s)`` with dense weights, traceable inside jit.

    One seed at a time: its W_r (0.6 MB at 400 neurons) stays in cache over the window's
    samples, where streaming all B reservoirs per sample is memory-bound (about 3x slower
    at B = 64). The window pipeline's fallback when the native kernel is unavailable.
    """
    import jax
    import jax.numpy as jnp

    def one_seed(arrays):
        seed_windows, w_in, w_rec = (a[None] for a in arrays)

        def body(carry, sample):
            state, total = carry
            state = _step(w_in, w_rec, state, sample)
            return (state, total + state * state), None

        zero = jnp.zeros(seed_windows.shape[:2] + (w_in.shape[1],), seed_windows.dtype)
        (_, total), _ = jax.lax.scan(body, (zero, zero), jnp.moveaxis(seed_windows, 2, 0))
        return total[0] / seed_windows.shape[2]

    return jax.lax.map(one_seed, (windows, input_weights, recurrent_weights))


def _compiled():
    # jax is imported on first use so that importing the package stays fast
    import jax
    import jax.numpy as jnp

    @jax.jit
    def trajectory(windows, initial_state, input_weights, recurrent_weights):
        def body(state, sample):
            state = _step(input_weights, recurrent_weights, state, sample)
            return state, state

        _, states = jax.lax.scan(body, initial_state, jnp.moveaxis(windows, 2, 0))
        return jnp.moveaxis(states, 0, 2)

    return trajectory, jax.jit(dense_features)


_cache: dict[str, object] = {}


def _trajectory(*args):
    if "trajectory" not in _cache:
        _cache["trajectory"], _cache["features"] = _compiled()
    return _cache["trajectory"](*args)


def _features(*args):
    if "features" not in _cache:
        _cache["trajectory"], _cache["features"] = _compiled()
    return _cache["features"](*args)
