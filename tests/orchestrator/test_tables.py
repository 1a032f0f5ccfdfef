"""results.csv spells every float as Python's repr does (shortest exact form), fast."""

from __future__ import annotations

import numpy as np
import pytest

from quadcosim.orchestrator.tables import TableWriter, format_csv_rows, read_table


def _repr_lines(block: np.ndarray) -> bytes:
    return "".join(",".join(map(repr, row)) + "\n" for row in block.tolist()).encode()


def test_every_magnitude_is_spelled_as_repr():
    """A million random bit patterns (every exponent), decimal-looking values, powers of ten,
    the edges of repr's positional range, signed zeros and subnormals."""
    rng = np.random.default_rng(20261214)
    bits = rng.integers(0, 2**64, size=1_000_000, dtype=np.uint64).view(np.float64)
    bits = bits[np.isfinite(bits)]
    decimal = np.round(rng.standard_normal(200_000) * 10.0 ** rng.integers(-12, 20, 200_000), 6)
    edges = np.array([10.0 ** e for e in range(-330, 309)] + [1e-5, 1e-4, 9.999999999999999e-5,
                      1.0000000000000001e-05, 1e16, 9999999999999998.0, 0.0, -0.0, 5e-324,
                      2.2250738585072014e-308, 1.7976931348623157e308, 1.5, -1.5e-7])
    values = np.concatenate([bits, decimal, -decimal, edges, -edges])
    values = values[: values.size // 8 * 8].reshape(-1, 8)
    assert format_csv_rows(values) == _repr_lines(values)


def test_non_finite_rows_and_single_values():
    block = np.array([[1.0, np.nan, -np.inf], [2.5e-6, 3.0, np.inf], [1e-7, 0.0001, 12.0]])
    assert format_csv_rows(block) == _repr_lines(block)
    assert format_csv_rows(np.array([[4.2e-5]])) == b"4.2e-05\n"
    assert format_csv_rows(np.zeros((0, 3))) == b""


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_table_writer_round_trip_and_partial(tmp_path, fmt):
    rng = np.random.default_rng(1)
    block = rng.standard_normal((1000, 4))
    writer = TableWriter(tmp_path, ["time", "a", "b", "c"], fmt)
    writer.write(block[:600])
    if fmt == "csv":  # readable while the run goes on
        time, columns = read_table(writer.partial_path)
        np.testing.assert_array_equal(time, block[:600, 0])
    writer.write(block[600:])
    path = writer.finish()
    assert path.name == f"results.{fmt}" and not writer.partial_path.exists()
    time, columns = read_table(path)
    np.testing.assert_array_equal(time, block[:, 0])
    np.testing.assert_array_equal(columns["c"], block[:, 3])


def test_a_line_cut_by_a_crash_is_dropped(tmp_path):
    path = tmp_path / "results.csv.partial"
    path.write_text("time,x\n0.0,1.0\n0.001,1.5\n0.002,1.2")  # the last line has no newline
    time, columns = read_table(path)
    assert time.tolist() == [0.0, 0.001] and columns["x"].tolist() == [1.0, 1.5]
