"""The echo state network: its construction (paper, Methods) and the properties it relies on."""

from dataclasses import replace

import numpy as np
import pytest

from agent.reservoir import EchoStateReservoir
from agent.standardizer import ChannelStandardizer


@pytest.fixture(scope="module")
def windows():
    rng = np.random.default_rng(11)
    return rng.standard_normal((2, 5, 30, 3))


@pytest.fixture(scope="module")
def reservoir(windows):
    return EchoStateReservoir(n_neurons=400, spectral_radius=0.9, density=0.1, random_state=[3, 7]).fit(windows)


def test_spectral_radius_is_the_requested_one(reservoir):
    for w in reservoir.recurrent_weights_:
        radius = np.max(np.abs(np.linalg.eigvals(w.astype(np.float64))))
        assert radius == pytest.approx(0.9, rel=1e-5)


def test_weights_are_uniform_and_sparse_as_specified(reservoir):
    w_in = reservoir.input_weights_
    assert w_in.min() >= -1 and w_in.max() <= 1
    # uniform on [-1, 1]: mean 0, variance 1/3 (1200 entries per seed: 5-sigma bounds)
    assert abs(w_in.mean()) < 5 * np.sqrt(1 / 3 / w_in.size)
    assert w_in.var() == pytest.approx(1 / 3, abs=0.05)
    n2 = 400 * 400
    for w in reservoir.recurrent_weights_:
        fraction = np.count_nonzero(w) / n2
        assert abs(fraction - 0.1) < 5 * np.sqrt(0.1 * 0.9 / n2)


def test_features_match_the_recurrence_written_out(reservoir, windows):
    features = reservoir.transform(windows)
    assert features.shape == (2, 5, 400)
    for b in range(2):
        w_in = reservoir.input_weights_[b].astype(np.float64)
        w_rec = reservoir.recurrent_weights_[b].astype(np.float64)
        for w in range(5):
            h = np.zeros(400)  # reset to zero at each window
            total = np.zeros(400)
            for u in windows[b, w]:
                h = np.tanh(w_in @ u + w_rec @ h)
                total += h**2
            np.testing.assert_allclose(features[b, w], total / len(windows[b, w]), rtol=1e-4, atol=1e-6)


def test_echo_state_property_forgets_the_initial_state(reservoir):
    rng = np.random.default_rng(5)
    long_window = rng.standard_normal((2, 1, 200, 3))
    h_a = rng.uniform(-1, 1, (2, 1, 400))
    h_b = rng.uniform(-1, 1, (2, 1, 400))
    states_a = reservoir.states(long_window, initial_state=h_a)
    states_b = reservoir.states(long_window, initial_state=h_b)
    gap = np.linalg.norm(states_a - states_b, axis=-1)[:, 0]  # (B, N_l)
    initial_gap = np.linalg.norm(h_a - h_b, axis=-1)[:, 0]
    assert np.all(gap[:, -1] < 1e-3 * initial_gap)
    assert np.all(gap[:, 100] < gap[:, 10])


def test_a_batched_call_equals_separate_calls(windows):
    batched = EchoStateReservoir(random_state=[3, 7]).fit(windows).transform(windows)
    for b, seed in enumerate([3, 7]):
        alone = EchoStateReservoir(random_state=[seed]).fit(windows[b : b + 1]).transform(windows[b : b + 1])
        np.testing.assert_allclose(batched[b], alone[0], rtol=1e-5, atol=1e-7)


def test_different_seeds_draw_different_reservoirs(reservoir):
    assert not np.allclose(reservoir.recurrent_weights_[0], reservoir.recurrent_weights_[1])


def test_standardizer_uses_prelearning_statistics_per_seed_and_channel():
    rng = np.random.default_rng(2)
    scale = np.array([[1.0, 10.0, 1e-3], [5.0, 0.1, 2.0]])
    offset = np.array([[0.0, 3.0, -1.0], [100.0, 0.0, 1.0]])
    prelearning = offset[:, None, None, :] + scale[:, None, None, :] * rng.standard_normal((2, 400, 10, 3))
    standardizer = ChannelStandardizer().fit(prelearning)
    z = standardizer.transform(prelearning)
    np.testing.assert_allclose(z.mean(axis=(1, 2)), 0.0, atol=1e-10)
    np.testing.assert_allclose(z.std(axis=(1, 2)), 1.0, rtol=1e-10)
    # a later window is mapped with the pre-learning statistics, not its own
    later = offset + 2 * scale
    z_later = standardizer.transform(np.broadcast_to(later[:, None, None, :], (2, 1, 10, 3)))
    # 4000 samples per channel: the estimated mean and std are within a few percent of the truth
    np.testing.assert_allclose(z_later, 2.0, atol=0.15)


def _recurrence_float64(reservoir, windows):
    """The features written out in float64 NumPy: h = tanh(W_i u + W_r h) from h = 0, mean of h^2."""
    out = np.zeros(windows.shape[:2] + (reservoir.n_neurons,))
    for b in range(windows.shape[0]):
        w_in = reservoir.input_weights_[b].astype(np.float64)
        w_rec = reservoir.recurrent_weights_[b].astype(np.float64)
        for w in range(windows.shape[1]):
            h = np.zeros(reservoir.n_neurons)
            for u in windows[b, w].astype(np.float32).astype(np.float64):
                h = np.tanh(w_in @ u + w_rec @ h)
                out[b, w] += h**2
    return out / windows.shape[2]


@pytest.mark.parametrize("group", [32, 8])  # the AVX-512 build's columns per group, the others'
def test_packing_keeps_every_weight_of_w_r_in_its_slice_and_group(group):
    from agent.esn_kernel import SLICE, pack

    reservoir = EchoStateReservoir(n_neurons=70, random_state=[1, 2]).fit(np.zeros((2, 1, 4, 3)))
    packed = pack(reservoir.input_weights_, reservoir.recurrent_weights_, group=group)
    groups = -(-70 // group)  # 70 columns padded to whole groups
    if group == 32:  # a byte per row
        columns = packed.lanes
    else:  # 3 bits per row in two little-endian 32-bit words, the slot's group in their top bytes
        words = np.ascontiguousarray(packed.lanes).view("<u4").astype(np.int64)  # (B, T, 2)
        columns = (words[..., :, None] >> (3 * np.arange(8))) & 7  # (B, T, 2, 8)
        columns = columns.reshape(*words.shape[:2], SLICE)
        slot_group = (words[..., 0] >> 24) | ((words[..., 1] >> 24) << 8)
        for b in range(2):
            blocks = np.arange(5 * groups)
            expected = np.repeat(blocks % groups, np.diff(packed.offsets[b]))
            np.testing.assert_array_equal(slot_group[b, : packed.offsets[b, -1]], expected)
    for b in range(2):
        rebuilt = np.zeros((80, group * groups), np.float32)  # 70 rows padded to 5 slices
        for s in range(5):
            for g in range(groups):
                start, end = packed.offsets[b, groups * s + g], packed.offsets[b, groups * s + g + 1]
                for k in range(start, end):
                    rows = SLICE * s + np.arange(SLICE)
                    np.add.at(rebuilt, (rows, group * g + columns[b, k]), packed.values[b, k])
        np.testing.assert_array_equal(rebuilt[:70, :70], reservoir.recurrent_weights_[b])
        assert not rebuilt[70:].any() and not rebuilt[:, 70:].any()
        np.testing.assert_array_equal(packed.input_weights_t[b, :, :70], reservoir.input_weights_[b].T)


@pytest.mark.parametrize("neurons", [400, 50, 37])
def test_native_kernel_features_match_the_recurrence_written_out(neurons):
    import jax
    import jax.numpy as jnp

    from agent import esn_kernel

    if not esn_kernel.available():
        pytest.skip(f"native reservoir kernel unavailable: {esn_kernel._state.get('reason')}")
    rng = np.random.default_rng(neurons)
    windows = rng.standard_normal((3, 2, 9, 3))
    reservoir = EchoStateReservoir(n_neurons=neurons, random_state=[4, 5, 6]).fit(windows)
    packed = esn_kernel.on_device(esn_kernel.pack(reservoir.input_weights_, reservoir.recurrent_weights_))
    native = np.asarray(jax.jit(esn_kernel.features)(jnp.asarray(windows, jnp.float32), packed))
    # float32 sums in another order than the float64 reference: a few float32 ulps of h^2 <= 1
    np.testing.assert_allclose(native, _recurrence_float64(reservoir, windows), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("neurons", [400, 37])
def test_native_kernel_computes_many_windows_as_it_computes_each_alone(neurons):
    """Pre-learning's many windows go 16 at a time (one per vector lane), act()'s one at a time:
    the same sums in the same order, so the same features bit for bit."""
    import jax.numpy as jnp

    from agent import esn_kernel

    if not esn_kernel.available():
        pytest.skip(f"native reservoir kernel unavailable: {esn_kernel._state.get('reason')}")
    rng = np.random.default_rng(neurons + 1)
    windows = rng.standard_normal((2, 37, 10, 3)).astype(np.float32)  # two blocks of 16 and 5 windows more
    reservoir = EchoStateReservoir(n_neurons=neurons, random_state=[2, 3]).fit(windows)
    packed = esn_kernel.on_device(esn_kernel.pack(reservoir.input_weights_, reservoir.recurrent_weights_))
    together = np.asarray(esn_kernel.features(jnp.asarray(windows), packed))
    alone = [np.asarray(esn_kernel.features(jnp.asarray(windows[:, w : w + 1]), packed)) for w in range(37)]
    np.testing.assert_array_equal(together, np.concatenate(alone, axis=1))
    np.testing.assert_allclose(together, _recurrence_float64(reservoir, windows), rtol=1e-5, atol=1e-6)


@pytest.mark.slow
def test_the_portable_kernel_build_computes_the_same_features():
    import jax
    import jax.numpy as jnp

    from agent import esn_kernel

    if esn_kernel._unavailable_reason() is not None:
        pytest.skip(f"native reservoir kernel unavailable: {esn_kernel._unavailable_reason()}")
    library = __import__("ctypes").CDLL(str(esn_kernel.build(portable=True)))
    jax.ffi.register_ffi_target(
        "cogmech_esn_features_portable", jax.ffi.pycapsule(library.CogmechEsnFeatures), platform="cpu"
    )
    rng = np.random.default_rng(3)
    windows = rng.standard_normal((2, 21, 6, 3))  # pre-learning's blocks of 8 and 16 windows, and single ones
    reservoir = EchoStateReservoir(n_neurons=45, random_state=[8, 9]).fit(windows)
    group = library.CogmechEsnGroupColumns()  # the portable build's, 8 (the AVX-512 build's is 32)
    weights = reservoir.input_weights_, reservoir.recurrent_weights_
    packed = esn_kernel.on_device(esn_kernel.pack(*weights, group=group))
    result = jax.ShapeDtypeStruct((2, 21, 45), jnp.float32)
    call = jax.ffi.ffi_call("cogmech_esn_features_portable", result, vmap_method="sequential")
    portable = np.asarray(
        call(jnp.asarray(windows, jnp.float32), packed.input_weights_t, packed.values, packed.lanes, packed.offsets)
    )
    np.testing.assert_allclose(portable, _recurrence_float64(reservoir, windows), rtol=1e-5, atol=1e-6)
    flags = esn_kernel.cpu_flags().split()
    if "avx2" in flags and "fma" in flags and "avx512f" not in flags and esn_kernel.available():
        # the AVX2 build's promise: the portable loops' fused multiply-adds in vector registers
        native = np.asarray(esn_kernel.features(jnp.asarray(windows, jnp.float32), packed))
        np.testing.assert_array_equal(native, portable)


def test_the_kernel_refuses_offsets_outside_its_slots():
    import jax
    import jax.numpy as jnp

    from agent import esn_kernel

    if not esn_kernel.available():
        pytest.skip(f"native reservoir kernel unavailable: {esn_kernel._state.get('reason')}")
    reservoir = EchoStateReservoir(n_neurons=20, random_state=[1]).fit(np.zeros((1, 1, 2, 3)))
    packed = esn_kernel.pack(reservoir.input_weights_, reservoir.recurrent_weights_)
    packed.offsets[0, -1] = packed.values.shape[1] + 5
    with pytest.raises(Exception, match="offsets of seed 0 are not slot ranges"):
        jax.block_until_ready(esn_kernel.features(jnp.zeros((1, 1, 2, 3), jnp.float32), esn_kernel.on_device(packed)))


def test_a_slot_naming_a_group_past_the_last_reads_the_last_one():
    import jax.numpy as jnp

    from agent import esn_kernel

    if not esn_kernel.available():
        pytest.skip(f"native reservoir kernel unavailable: {esn_kernel._state.get('reason')}")
    if esn_kernel.group_columns() != 8:
        pytest.skip("the lane words (and the group they name) are the 8-column layout's")
    reservoir = EchoStateReservoir(n_neurons=20, random_state=[1]).fit(np.zeros((1, 1, 2, 3)))
    packed = esn_kernel.pack(reservoir.input_weights_, reservoir.recurrent_weights_)  # 3 groups of 8 columns
    windows = jnp.asarray(np.random.default_rng(0).standard_normal((1, 9, 6, 3)), jnp.float32)  # a block of 8, and 1
    hostile, last = packed.lanes.copy(), packed.lanes.copy()
    hostile[..., [3, 7]] = 0xFF  # group 65535 in every slot's words
    last[..., 3], last[..., 7] = 2, 0  # group 2, the last
    found = np.asarray(esn_kernel.features(windows, esn_kernel.on_device(replace(packed, lanes=hostile))))
    expected = np.asarray(esn_kernel.features(windows, esn_kernel.on_device(replace(packed, lanes=last))))
    assert np.isfinite(found).all()
    np.testing.assert_array_equal(found, expected)
