"""Known-answer tests of the recorded sea (degwec_plant.wave_records): reading and validating
CSV records, interpolation, range checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from degwec_plant.excitation import ExcitationSource, OutOfRecordError
from degwec_plant.wave_records import MAX_RECORD_FILE_BYTES, RecordFormatError, WaveRecord

#: the published-record excerpt of the repository (``tests/data``; its source is stated there)
EXCERPT_CSV = Path(__file__).resolve().parents[3] / "tests" / "data" / "wave_records_excerpt.csv"
needs_excerpt = pytest.mark.skipif(not EXCERPT_CSV.is_file(),
                                   reason="needs the repository's tests/data (a source checkout)")


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.fixture
def record_csv(tmp_path) -> Path:
    return _write(tmp_path / "waves.csv",
                  "time_s,seed_1_Nm,seed_2_Nm\n"
                  "0,0,10\n"
                  "0.2,100,20\n"
                  "0.4,-100,30\n"
                  "0.6,50,40\n")


def test_record_interpolation_exact_at_samples_and_linear_between(record_csv):
    rec = WaveRecord.from_csv(record_csv, "seed_1_Nm")
    assert (rec.t_start, rec.t_end, rec.column) == (0.0, 0.6, "seed_1_Nm")
    assert rec.columns == ("seed_1_Nm", "seed_2_Nm")
    np.testing.assert_array_equal(rec.excitation([0.0, 0.2, 0.4, 0.6]), [0, 100, -100, 50])
    np.testing.assert_allclose(rec.excitation([0.1, 0.3, 0.35, 0.5]), [50, 0, -50, -25],
                               atol=1e-9)
    assert rec.rms_Nm == pytest.approx(math.sqrt((100**2 + 100**2 + 50**2) / 4))
    assert isinstance(rec, ExcitationSource)


def test_record_column_by_index_and_default(record_csv):
    np.testing.assert_array_equal(WaveRecord.from_csv(record_csv, 2).torque_Nm, [10, 20, 30, 40])
    assert WaveRecord.from_csv(record_csv).column == "seed_1_Nm"
    with pytest.raises(RecordFormatError, match="column 0 .* is the time column"):
        WaveRecord.from_csv(record_csv, 0)
    with pytest.raises(RecordFormatError, match="column index 3 does not exist"):
        WaveRecord.from_csv(record_csv, 3)


def test_record_missing_column_lists_available(record_csv):
    with pytest.raises(RecordFormatError,
                       match="'seed_4_Nm' not found; available torque columns: seed_1_Nm, "
                             "seed_2_Nm"):
        WaveRecord.from_csv(record_csv, "seed_4_Nm")


def test_record_without_header_and_with_comments(tmp_path):
    path = _write(tmp_path / "plain.csv", "# exported torque\n\n0,1\n1,3\n")
    rec = WaveRecord.from_csv(path)
    assert rec.column == "column_1"
    assert float(rec.excitation(0.5)) == 2.0


@pytest.mark.parametrize("body, pattern", [
    ("time_s,d\n0,1\n0.4,2\n0.2,3\n",
     r"line 4: time goes backwards: time_s = 0.2 s after 0.4 s on line 3: expected strictly"),
    ("time_s,d\n0,1\n0.2,2\n0.2,3\n", r"line 4: duplicate time: time_s = 0.2 s after 0.2 s"),
    ("time_s,d\n0,1\n", r"1 data row\(s\): expected at least 2"),
    ("time_s,d\n", r"0 data row\(s\): expected at least 2"),
    ("", r"no data"),
    ("time_s,d\n0,1\n0.2,nan\n", r"line 3, column 'd': value 'nan' is not finite"),
    ("time_s,d\n0,1\ninf,2\n", r"line 3, column 'time_s': value 'inf' is not finite"),
    ("time_s,d\n0,1\n0.2,abc\n", r"line 3, column 'd': 'abc' is not a number"),
    ("time_s,d\n0,1\n0.2,2,3\n", r"line 3: found 3 fields: expected 2"),
    ("time_s\n0\n1\n", r"line 1: found 1 column: expected a time column"),
    ("time_s,d,d\n0,1,2\n1,2,3\n", r"column name 'd' appears twice"),
    ("time_s,d\n0,1\n0.2,2\n0.4,1\n1.4,3\n1.6,2\n",
     r"line 5: gap in the record: time_s jumps from 0.4 s \(line 4\) to 1.4 s, 1 s where the "
     r"median step is 0.2 s"),
    ("time_s,__import__('os')\n0,1\n", r"1 data row"),
])
def test_record_format_errors(tmp_path, body, pattern):
    path = _write(tmp_path / "bad.csv", body)
    with pytest.raises(RecordFormatError, match=pattern):
        WaveRecord.from_csv(path)


def test_record_refuses_oversized_and_missing_files(record_csv, tmp_path):
    with pytest.raises(RecordFormatError, match=r"bytes: expected at most 10 bytes"):
        WaveRecord.from_csv(record_csv, max_bytes=10)
    assert MAX_RECORD_FILE_BYTES >= 10_000_000
    with pytest.raises(RecordFormatError, match="does not exist"):
        WaveRecord.from_csv(tmp_path / "nope.csv")


def test_record_from_arrays_is_validated():
    with pytest.raises(RecordFormatError, match="sample 2: time goes backwards"):
        WaveRecord([0.0, 1.0, 0.5], [1.0, 2.0, 3.0])
    with pytest.raises(RecordFormatError, match="expected two 1-D arrays of the same length"):
        WaveRecord([0.0, 1.0], [1.0])


def test_record_evaluation_outside_range_names_time_and_range(record_csv):
    rec = WaveRecord.from_csv(record_csv, "seed_2_Nm")
    with pytest.raises(OutOfRecordError,
                       match=r"requested time 0.7 s lies outside the recorded range "
                             r"\[0.0, 0.6\] s"):
        rec.excitation([0.1, 0.7])
    with pytest.raises(OutOfRecordError, match="requested time -0.1 s"):
        rec.excitation(-0.1)
    # Rounding of t0 + k * step at the very end is tolerated.
    assert float(rec.excitation(0.6 + 1e-12)) == 40.0


@needs_excerpt
def test_published_record_format_loads():
    rec = WaveRecord.from_csv(EXCERPT_CSV, "seed_4_Nm")
    assert rec.columns == ("seed_1_Nm", "seed_4_Nm", "seed_7_Nm")
    assert (rec.t_start, rec.t_end, rec.time_s.size) == (0.0, 680.0, 3401)
    assert 1.0e6 < np.std(rec.torque_Nm) < 2.0e6
    np.testing.assert_array_equal(WaveRecord.from_csv(EXCERPT_CSV, 2).torque_Nm,
                                  rec.torque_Nm)
