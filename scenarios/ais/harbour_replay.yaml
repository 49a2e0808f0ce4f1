# Recorded traffic replayed: the USV crosses the harbour approach westbound while the vessels of the
# bundled recording (synthetic_harbour.nmea: five vessels encoded from simulated tracks with pyais, see
# README.md here) go about their business.  The cargo vessel USVLAB TRADER comes down the fairway from
# the north and crosses ahead from starboard: the USV gives way to it.  The replay starts at 12:04:18 UTC
# of the recording; vessels appear and disappear as the recording has them.
# The own ship's stack is the paper's (Wang, Du & Tao): Fossen USV (Table 1), LOS, PD, Table 2 parameters.
name: harbour_replay
description: "USV westbound across a harbour approach among replayed AIS traffic (synthetic recording)"
duration: 360.0
dt: 0.1                       # s, sampling period T (Table 2)
d_min: 100.0                  # m, safe distance between centres: the cargo vessel is 120 m long (Table 2 has 20 m for 8 m hulls)
origin: {lat: 63.44, lon: 10.38}   # the NED origin the recording is projected about
own_ship:
  position: [1000.0, 1000.0]  # [north, east] m
  heading: -1.5707963267948966   # west
  speed: 5.0
  length: 8.0
  waypoints: [[1000.0, 1000.0], [1000.0, -600.0]]
engine: {stop_at_goal: true}
components:
  traffic:
    kind: ais_replay
    params: {file: synthetic_harbour.nmea, start: "2026-06-01T12:04:18Z", max_gap: 60.0}
  guidance:   {kind: los, params: {lookahead: 40.0, acceptance_radius: 10.0, switch_on_passing: true}}
  avoidance:  {kind: pvo}
