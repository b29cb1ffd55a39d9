"""The guard against the kernel's cap on memory mappings (process_limits)."""

import jax
import jax.numpy as jnp

from shiproute_jax import process_limits


def _pretend(monkeypatch, tmp_path, mappings: int, limit: int):
    maps = tmp_path / "maps"
    maps.write_text("m\n" * mappings)
    cap = tmp_path / "max_map_count"
    cap.write_text(f"{limit}\n")
    monkeypatch.setattr(process_limits, "MAPS", maps)
    monkeypatch.setattr(process_limits, "MAP_LIMIT", cap)


def _compiled_twice():
    @jax.jit
    def double(x):
        return 2 * x

    double(jnp.ones(3)).block_until_ready()
    return double


def test_caches_are_dropped_only_past_the_share_of_the_cap(monkeypatch, tmp_path):
    double = _compiled_twice()
    _pretend(monkeypatch, tmp_path, mappings=499, limit=1000)
    assert not process_limits.release_compiled_code_if_needed(share=0.5)
    assert double._cache_size() == 1  # kept
    _pretend(monkeypatch, tmp_path, mappings=500, limit=1000)
    assert process_limits.release_compiled_code_if_needed(share=0.5)
    assert double._cache_size() == 0  # compiled code released
    assert float(double(jnp.ones(3))[0]) == 2.0  # and compiled again on use


def test_without_proc_nothing_happens(monkeypatch, tmp_path):
    monkeypatch.setattr(process_limits, "MAPS", tmp_path / "absent")
    monkeypatch.setattr(process_limits, "MAP_LIMIT", tmp_path / "absent_too")
    assert process_limits.mapping_count() is None and process_limits.mapping_limit() is None
    assert not process_limits.release_compiled_code_if_needed(share=0.0)


def test_the_real_counts_are_read_on_linux():
    count, limit = process_limits.mapping_count(), process_limits.mapping_limit()
    if count is None:  # not Linux
        return
    assert count > 10 and limit > count
