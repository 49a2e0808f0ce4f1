"""Recorded AIS traffic: reading NMEA and archive CSVs, cleaning outliers, and tracks in the NED frame."""

from __future__ import annotations

import itertools
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvlab.contract.errors import ConfigError
from usvlab.contract.geo import from_ned, to_ned
from usvlab_ais.recording import KNOT, REPORT_COLUMNS, read_recording, summary
from usvlab_ais.synthetic import CORRUPT, GAP, ORIGIN, OUTLIER, VESSELS, nmea_lines, simulate, write_csv, write_synthetic
from usvlab_ais.tracks import TrackSet, clean

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "scenarios" / "ais" / "synthetic_harbour.nmea"
DATA = ROOT / "tests" / "data" / "ais"
DMA = DATA / "synthetic_dma.csv"
MARINECADASTRE = DATA / "synthetic_marinecadastre.csv"


@pytest.fixture(scope="module")
def shipped():
    return read_recording(SHIPPED)


# ------------------------------------------------------------------------------------------ the shipped recording


def _unix_lines(path: Path) -> bytes:
    """A file's bytes with any CRLF line ends (a checkout's choice) as LF."""
    return path.read_bytes().replace(b"\r\n", b"\n")


def test_shipped_recording_is_small_and_regenerates_byte_for_byte(tmp_path):
    assert SHIPPED.stat().st_size < 300_000
    again = write_synthetic(tmp_path / "again.nmea").read_bytes()
    assert write_synthetic(tmp_path / "twice.nmea").read_bytes() == again
    assert again == _unix_lines(SHIPPED)
    assert write_csv(tmp_path / "dma.csv", "dma").read_bytes() == _unix_lines(DMA)
    assert write_csv(tmp_path / "mc.csv", "marinecadastre").read_bytes() == _unix_lines(MARINECADASTRE)
    assert write_synthetic(tmp_path / "other.nmea", seed=1).read_bytes() != again


def test_shipped_recording_has_the_vessels_names_and_lengths(shipped):
    assert shipped.layout == "nmea"
    assert shipped.source == str(SHIPPED)
    assert sorted(shipped.vessels) == sorted(v.mmsi for v in VESSELS)
    for v in VESSELS:
        info = shipped.vessels[v.mmsi]
        # class A names and dimensions only come with type 5, a two-sentence message: it was assembled
        assert info.name == v.name
        assert info.length == v.bow + v.stern
        assert info.beam == v.port + v.starboard
        assert info.ship_type == v.ship_type
    assert list(shipped.reports.columns) == list(REPORT_COLUMNS)
    assert shipped.reports["mmsi"].dtype == np.int64
    assert shipped.reports["time"].dtype == np.float64
    assert shipped.reports.equals(shipped.reports.sort_values(["mmsi", "time"]).reset_index(drop=True))


def test_shipped_recording_counts_messages_and_rejects(shipped):
    lines, delivered = nmea_lines()
    _, statics = simulate()
    expected = Counter(str(r.msg_type) for r in delivered)
    expected.update(str(data["type"]) for _, data in statics)
    assert shipped.messages == dict(expected)
    assert set(shipped.messages) == {"1", "3", "5", "18", "24"}
    assert shipped.messages["5"] == sum(1 for _, d in statics if d["type"] == 5) > 0
    assert sum(1 for line in lines if "!AIVDM,2,1," in line) == shipped.messages["5"]  # type 5 spans two sentences
    # the two corrupted lines, and nothing else, are rejected
    assert shipped.rejects == {"undecodable": len(CORRUPT)}
    assert len(shipped.reports) == len(delivered)


def test_shipped_recording_units(shipped):
    rep = shipped.reports
    ferry = rep[rep["mmsi"] == VESSELS[0].mmsi]
    assert np.allclose(ferry["sog"], 19.4 * KNOT)  # 10 m/s, reported as 19.4 kn
    assert np.allclose(ferry["cog"], math.radians(45.0))
    sailor = rep[rep["mmsi"] == VESSELS[3].mmsi]
    assert sailor["heading"].isna().all()  # class B heading 511: not available
    assert (sailor["msg_type"] == 18).all()
    assert rep["time"].min() == pytest.approx(1780315200 + 3)  # 2026-06-01T12:00:00Z and the vessels' phase


def test_summary_is_json_and_describes_the_recording(shipped):
    info = summary(shipped)
    json.dumps(info)
    assert info["layout"] == "nmea"
    assert [v["mmsi"] for v in info["vessels"]] == sorted(v.mmsi for v in VESSELS)
    assert {v["name"] for v in info["vessels"]} == {v.name for v in VESSELS}
    assert sum(v["reports"] for v in info["vessels"]) == len(shipped.reports)
    assert info["time"]["start"].startswith("2026-06-01T12:00:0")
    assert 1100 < info["time"]["seconds"] < 1300
    assert 63.40 < info["area"]["lat_min"] < info["area"]["lat_max"] < 63.48
    assert info["rejects"] == {"undecodable": 2}


# ------------------------------------------------------------------------------------------ outliers


def test_the_outlier_is_dropped_and_counted(shipped):
    kept, dropped = clean(shipped.reports)
    assert dropped == 1
    gone = shipped.reports.merge(kept, how="left", indicator=True)
    gone = gone[gone["_merge"] == "left_only"]
    assert len(gone) == 1
    assert int(gone["mmsi"].iloc[0]) == OUTLIER[0]
    assert abs(float(gone["time"].iloc[0]) - (1780315200 + OUTLIER[1])) < 10
    # everything after the jump is kept
    ferry = shipped.reports["mmsi"] == OUTLIER[0]
    assert (kept["mmsi"] == OUTLIER[0]).sum() == ferry.sum() - 1


def _straight(n: int, jump: int | None, speed: float = 5.0, dt: float = 10.0) -> pd.DataFrame:
    t = np.arange(n) * dt
    north = speed * t
    east = np.zeros(n)
    if jump is not None:
        east[jump] += 3000.0
    lon, lat = from_ned(ORIGIN, np.column_stack([north, east]))
    return pd.DataFrame({"mmsi": 1, "time": 1e9 + t, "lat": lat, "lon": lon, "sog": speed, "cog": 0.0,
                         "heading": 0.0, "msg_type": 1})  # fmt: skip


@given(n=st.integers(4, 40), where=st.data())
def test_a_single_jump_drops_only_the_jump(n, where):
    jump = where.draw(st.integers(0, n - 1))
    kept, dropped = clean(_straight(n, jump))
    assert dropped == 1
    assert len(kept) == n - 1
    assert 1e9 + jump * 10.0 not in set(kept["time"])
    assert clean(_straight(n, None))[1] == 0


# ------------------------------------------------------------------------------------------ CSV layouts


@pytest.mark.parametrize("path, layout", [(DMA, "dma"), (MARINECADASTRE, "marinecadastre")])
def test_csv_layouts_give_the_same_tracks_as_the_nmea(shipped, path, layout):
    rec = read_recording(path)
    assert rec.layout == layout
    assert rec.messages == {"csv": len(shipped.reports)}
    assert rec.rejects == {}
    for mmsi, info in shipped.vessels.items():
        assert rec.vessels[mmsi].name == info.name
        assert rec.vessels[mmsi].length == info.length
        assert rec.vessels[mmsi].ship_type == info.ship_type
    a, _ = clean(shipped.reports)
    b, dropped = clean(rec.reports)
    assert dropped == 1
    assert a["mmsi"].tolist() == b["mmsi"].tolist()
    assert np.array_equal(a["time"].to_numpy(), b["time"].to_numpy())
    pa = to_ned(ORIGIN, a["lon"].to_numpy(), a["lat"].to_numpy())
    pb = to_ned(ORIGIN, b["lon"].to_numpy(), b["lat"].to_numpy())
    assert np.abs(pa - pb).max() < 1.0
    assert np.allclose(a["sog"], b["sog"], atol=1e-9)
    assert np.allclose(a["cog"], b["cog"], atol=1e-9)
    ta = TrackSet.from_recording(shipped, ORIGIN)
    tb = TrackSet.from_recording(rec, ORIGIN)
    assert ta.names == tb.names and np.array_equal(ta.lengths, tb.lengths)
    for t in np.linspace(0.0, 1200.0, 97):
        present_a, pos_a, vel_a = ta.at(t)
        present_b, pos_b, vel_b = tb.at(t)
        assert np.array_equal(present_a, present_b)
        assert np.abs(pos_a[present_a] - pos_b[present_b]).max(initial=0.0) < 1.0
        assert np.abs(vel_a[present_a] - vel_b[present_b]).max(initial=0.0) < 0.5


def test_csv_rows_that_are_not_usable_are_counted(tmp_path):
    lines = DMA.read_text().splitlines()
    header, row = lines[0], lines[1].split(",")
    base = lines[0:1] + lines[1:4]
    station = list(row)
    station[1] = "Base Station"
    no_pos = list(row)
    no_pos[3] = "91.000000"
    bad_time = list(row)
    bad_time[0] = "yesterday"
    path = tmp_path / "rows.csv"
    path.write_text("\n".join([*base, ",".join(station), ",".join(no_pos), ",".join(bad_time), lines[1]]) + "\n")
    rec = read_recording(path)
    assert header.startswith("# Timestamp,Type of mobile,MMSI")
    assert rec.layout == "dma"
    assert rec.messages == {"csv": 7}
    assert rec.rejects == {"not_vessel": 1, "no_position": 1, "no_time": 1, "duplicate": 1}
    assert len(rec.reports) == 3


# ------------------------------------------------------------------------------------------ NMEA details


def _sentences(path: Path) -> list[tuple[int, str]]:
    out = []
    for line in path.read_text().splitlines():
        tag, sentence = line[1:].split("\\", 1)
        out.append((int(tag.split("c:")[1].split("*")[0]), sentence))
    return out


def test_leading_timestamps_read_like_tag_blocks(tmp_path, shipped):
    from datetime import UTC, datetime

    lines = []
    for i, (unix, sentence) in enumerate(_sentences(SHIPPED)):
        stamp = datetime.fromtimestamp(unix, tz=UTC)
        text = stamp.strftime("%Y-%m-%dT%H:%M:%SZ") if i % 2 else stamp.strftime("%Y-%m-%d %H:%M:%S")
        lines.append(f"{text}{' ' if i % 3 else ','}{sentence}")
    path = tmp_path / "leading.log"
    path.write_text("\n".join(lines) + "\n")
    rec = read_recording(path)
    assert rec.layout == "nmea"
    assert rec.messages == shipped.messages
    pd.testing.assert_frame_equal(rec.reports, shipped.reports)


def test_lines_without_time_duplicates_and_lost_fragments_are_counted(tmp_path):
    lines = SHIPPED.read_text().splitlines()
    first_of_five = next(i for i, line in enumerate(lines) if "!AIVDM,2,1," in line)
    position = next(i for i, line in enumerate(lines) if "!AIVDM,1,1,," in line)
    sentence = lines[position].split("\\")[2]
    edited = lines[: first_of_five + 1] + lines[first_of_five + 2 :]  # the second fragment of one type 5 lost
    edited += [lines[position], sentence, "$GPGLL,6326.4,N,01022.8,E,120000,A*00"]
    ms = lines[position].replace("c:", "c:").split("\\")  # a c: in milliseconds
    unix = int(ms[1].split("c:")[1].split("*")[0])
    body = f"s:usvlab,c:{unix * 1000 + 500}"
    check = 0
    for ch in body.encode():
        check ^= ch
    edited.append(f"\\{body}*{check:02X}\\{sentence}")
    edited.append(f"\\{body}*00\\{sentence}")  # a tag block with a wrong checksum
    path = tmp_path / "edited.nmea"
    path.write_text("\n".join(edited) + "\n")
    rec = read_recording(path)
    assert rec.rejects == {"duplicate": 1, "incomplete": 1, "no_time": 1, "not_ais": 1, "undecodable": 3}
    times = rec.reports["time"].to_numpy()
    assert (np.abs(times - (unix + 0.5)) < 1e-3).sum() == 1


def test_not_available_values_become_nan(tmp_path):
    from pyais import encode_dict

    from usvlab_ais.synthetic import tag_block

    fields = {"type": 1, "msg_type": 1, "mmsi": 257000001, "lat": 63.44, "lon": 10.38, "speed": 102.3, "course": 360.0,
              "heading": 511}  # fmt: skip
    lines = [tag_block("usvlab", 1780315200) + s for s in encode_dict(fields, talker_id="AI", sentence_type="VDM")]
    fields.update(lat=91.0, lon=181.0)
    lines += [tag_block("usvlab", 1780315210) + s for s in encode_dict(fields, talker_id="AI", sentence_type="VDM")]
    path = tmp_path / "na.nmea"
    path.write_text("\n".join(lines) + "\n")
    rec = read_recording(path)
    row = rec.reports.iloc[0]
    assert len(rec.reports) == 1 and rec.rejects == {"no_position": 1}
    assert math.isnan(row["sog"]) and math.isnan(row["cog"]) and math.isnan(row["heading"])
    # no SOG/COG: the track takes the chord (here: none, a single report) and stays put
    present, pos, vel = TrackSet.from_reports(rec.reports, ORIGIN).at(0.0)
    assert present.all() and np.allclose(pos, 0.0, atol=1e-6) and np.allclose(vel, 0.0)


# ------------------------------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    "name, words",
    [
        ("unknown_layout.csv", ["dma", "marinecadastre", "'vessel_id'", "columns seen"]),
        ("nothing_usable.nmea", ["no usable", "no_time"]),
        ("missing.nmea", ["does not exist"]),
    ],
)
def test_unusable_files_raise_config_errors_naming_file_and_field(name, words):
    path = DATA / name
    with pytest.raises(ConfigError) as err:
        read_recording(path, field="traffic.recording")
    assert err.value.source == str(path)
    assert [f for f, _ in err.value.problems] == ["traffic.recording"]
    assert str(path) in str(err.value)
    for word in words:
        assert word in err.value.problems[0][1]


def test_empty_file_and_directory_raise_config_errors(tmp_path):
    empty = tmp_path / "empty.nmea"
    empty.write_text("\n\n")
    for path in (empty, tmp_path):
        with pytest.raises(ConfigError) as err:
            read_recording(path)
        assert err.value.source == str(path) and err.value.problems[0][0] == "file"


# ------------------------------------------------------------------------------------------ tracks


def test_tracks_reproduce_the_shipped_reports(shipped):
    kept, _ = clean(shipped.reports)
    tracks = TrackSet.from_reports(kept, ORIGIN)
    assert tracks.mmsi.tolist() == sorted(v.mmsi for v in VESSELS)
    assert tracks.names == [str(m) for m in tracks.mmsi]
    assert np.isnan(tracks.lengths).all()
    expected = to_ned(ORIGIN, kept["lon"].to_numpy(), kept["lat"].to_numpy())
    for i, mmsi in enumerate(tracks.mmsi):
        mine = (kept["mmsi"] == mmsi).to_numpy()
        for t, p in zip(kept["time"].to_numpy()[mine] - tracks.start, expected[mine]):
            present, pos, _ = tracks.at(float(t))
            assert present[i]
            assert np.hypot(*(pos[i] - p)) < 1e-6
    named = TrackSet.from_recording(shipped, ORIGIN)
    assert named.names == [v.name for v in sorted(VESSELS, key=lambda v: v.mmsi)]
    assert named.lengths.tolist() == [v.bow + v.stern for v in sorted(VESSELS, key=lambda v: v.mmsi)]


def test_the_gap_makes_the_vessel_absent(shipped):
    tracks = TrackSet.from_recording(shipped, ORIGIN)
    i = tracks.mmsi.tolist().index(GAP[0])
    t0 = 1780315200 - tracks.start  # the synthetic start, in the tracks' time
    before, after = t0 + GAP[1], t0 + GAP[2]
    assert tracks.at(before)[0][i] and tracks.at(after)[0][i]
    for t in np.linspace(before + 0.5, after - 0.5, 25):
        present, pos, vel = tracks.at(t)
        assert not present[i] and np.isnan(pos[i]).all() and np.isnan(vel[i]).all()
        assert tracks.first_present(t)[i] == pytest.approx(after)
    assert tracks.at(before - 5.0)[0][i] and tracks.at(after + 5.0)[0][i]
    # outside a vessel's span it is absent, and never present again after its last report
    first, last = tracks.span(i)
    assert not tracks.at(first - 1.0)[0][i] and not tracks.at(last + 1.0)[0][i]
    assert np.isnan(tracks.first_present(last + 1.0)[i])
    assert tracks.first_present(-100.0)[i] == pytest.approx(first)


def test_the_express_reports_every_two_seconds_and_the_tug_faster_in_its_turn(shipped):
    rep = shipped.reports
    express = rep[rep["mmsi"] == 257500050]["time"].diff().dropna().round().astype(int)
    assert Counter(express) == {2: len(express) - 1, 4: 1}  # one of its reports is a corrupted line
    tug = rep[rep["mmsi"] == 257300030]
    turning = tug[tug["msg_type"] == 3]["time"].diff().dropna()
    assert turning.min() >= 3.0 and turning.max() <= 4.0
    straight = tug[tug["msg_type"] == 1]["time"].diff().dropna()
    assert (straight.round() == 10).mean() > 0.9


@st.composite
def tracks_and_reports(draw):
    n_vessels = draw(st.integers(1, 4))
    rows = []
    for k in range(n_vessels):
        n = draw(st.integers(1, 12))
        gaps = draw(st.lists(st.floats(0.5, 120.0), min_size=n - 1, max_size=n - 1))
        t = 1e9 + draw(st.floats(0.0, 50.0)) + np.concatenate([[0.0], np.cumsum(gaps)])
        pts = np.array(draw(st.lists(st.tuples(st.floats(-3000, 3000), st.floats(-3000, 3000)), min_size=n, max_size=n)))
        sog = np.array(draw(st.lists(st.one_of(st.floats(0.0, 15.0), st.just(np.nan)), min_size=n, max_size=n)))
        cog = np.array(draw(st.lists(st.one_of(st.floats(0.0, 6.28), st.just(np.nan)), min_size=n, max_size=n)))
        lon, lat = from_ned(ORIGIN, pts)
        for j in range(n):
            rows.append((100 + k, t[j], lat[j], lon[j], sog[j], cog[j], np.nan, 1))
    return pd.DataFrame(rows, columns=list(REPORT_COLUMNS))


@given(reports=tracks_and_reports(), probe=st.floats(0.05, 0.95))
def test_tracks_pass_through_reports_and_velocity_is_the_derivative(reports, probe):
    tracks = TrackSet.from_reports(reports, ORIGIN, max_gap=60.0)
    expected = to_ned(ORIGIN, reports["lon"].to_numpy(), reports["lat"].to_numpy())
    times = reports["time"].to_numpy() - tracks.start
    for (mmsi, t), p in zip(zip(reports["mmsi"], times), expected):
        i = tracks.mmsi.tolist().index(mmsi)
        present, pos, vel = tracks.at(float(t))
        assert present[i]
        assert np.hypot(*(pos[i] - p)) < 1.0
        assert np.isfinite(vel[i]).all()
    # inside every segment: present when short, absent when longer than max_gap; velocity = d position / dt
    for i, mmsi in enumerate(tracks.mmsi):
        mine = np.sort(times[(reports["mmsi"] == mmsi).to_numpy()])
        for a, b in itertools.pairwise(mine):
            t = a + probe * (b - a)
            present, pos, vel = tracks.at(t)
            if b - a > 60.0:
                assert not present[i]
                assert tracks.first_present(t)[i] == pytest.approx(b)
                continue
            assert present[i]
            e = 1e-4 * (b - a)
            p_plus, p_minus = tracks.at(t + e)[1][i], tracks.at(t - e)[1][i]
            numeric = (p_plus - p_minus) / (2 * e)
            assert np.allclose(vel[i], numeric, rtol=1e-4, atol=1e-3 * (1.0 + np.abs(vel[i]).max()))
