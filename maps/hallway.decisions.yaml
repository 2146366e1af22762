# Decision points of hallway.yaml, written by make_hallway.py (see services/map/src/decisions.rs
# for the format). Headings in degrees, map frame: 0 east, 90 north, 180 west, -90 south.
map: hallway.yaml
points:
  - id: 1
    name: "west junction"
    position: [5.0, 10.0]
    radius_m: 2.0
    arrivals:
      - heading_deg: 180
        straight: { goal: [2.0, 10.0], name: "main corridor, west end" }
        left: { point: 2 }
        right: { goal: [5.0, 17.0], name: "west corridor, north end" }
      - heading_deg: -90
        straight: { point: 2 }
        left: { point: 8 }
        right: { goal: [2.0, 10.0], name: "main corridor, west end" }
      - heading_deg: 90
        straight: { goal: [5.0, 17.0], name: "west corridor, north end" }
        left: { goal: [2.0, 10.0], name: "main corridor, west end" }
        right: { point: 8 }
      - heading_deg: 0
        straight: { point: 8 }
        left: { goal: [5.0, 17.0], name: "west corridor, north end" }
        right: { point: 2 }
  - id: 2
    name: "south-west junction"
    position: [5.0, 3.0]
    radius_m: 2.0
    arrivals:
      - heading_deg: -90
        left: { point: 3 }
        right: { goal: [2.0, 3.0], name: "south corridor, west end" }
      - heading_deg: 180
        straight: { goal: [2.0, 3.0], name: "south corridor, west end" }
        right: { point: 1 }
      - heading_deg: 0
        straight: { point: 3 }
        left: { point: 1 }
  - id: 3
    name: "south-east corner"
    position: [15.0, 3.0]
    radius_m: 2.0
    arrivals:
      - heading_deg: 0
        straight: { point: 4 }
        left: { point: 4 }
      - heading_deg: -90
        straight: { point: 2 }
        right: { point: 2 }
  - id: 4
    name: "centre junction"
    position: [15.0, 10.0]
    radius_m: 2.0
    arrivals:
      - heading_deg: 0
        straight: { point: 10 }
        left: { point: 6 }
        right: { point: 3 }
      - heading_deg: 180
        straight: { point: 8 }
        left: { point: 3 }
        right: { point: 6 }
      - heading_deg: -90
        straight: { point: 3 }
        left: { point: 10 }
        right: { point: 8 }
      - heading_deg: 90
        straight: { point: 6 }
        left: { point: 8 }
        right: { point: 10 }
  - id: 5
    name: "east junction"
    position: [25.0, 10.0]
    radius_m: 2.0
    arrivals:
      - heading_deg: 0
        straight: { goal: [28.0, 10.0], name: "main corridor, east end" }
        left: { point: 7 }
        right: { goal: [25.0, 7.0], name: "east corridor, dead end" }
      - heading_deg: 180
        straight: { point: 10 }
        left: { goal: [25.0, 7.0], name: "east corridor, dead end" }
        right: { point: 7 }
      - heading_deg: -90
        straight: { goal: [25.0, 7.0], name: "east corridor, dead end" }
        left: { goal: [28.0, 10.0], name: "main corridor, east end" }
        right: { point: 10 }
      - heading_deg: 90
        straight: { point: 7 }
        left: { point: 10 }
        right: { goal: [28.0, 10.0], name: "main corridor, east end" }
  - id: 6
    name: "north-west corner"
    position: [15.0, 17.0]
    radius_m: 2.0
    arrivals:
      - heading_deg: 90
        straight: { point: 7 }
        right: { point: 7 }
      - heading_deg: 180
        straight: { point: 4 }
        left: { point: 4 }
  - id: 7
    name: "north-east junction"
    position: [25.0, 17.0]
    radius_m: 2.0
    arrivals:
      - heading_deg: 0
        straight: { goal: [28.0, 17.0], name: "north corridor, east end" }
        right: { point: 5 }
      - heading_deg: 90
        left: { point: 6 }
        right: { goal: [28.0, 17.0], name: "north corridor, east end" }
      - heading_deg: 180
        straight: { point: 6 }
        left: { point: 5 }
  - id: 8
    name: "meeting room door"
    position: [10.0, 10.0]
    radius_m: 1.5
    arrivals:
      - heading_deg: 0
        straight: { point: 4 }
        left: { goal: [10.0, 14.5], name: "meeting room" }
      - heading_deg: 180
        straight: { point: 1 }
        right: { goal: [10.0, 14.5], name: "meeting room" }
      - heading_deg: -90
        left: { point: 4 }
        right: { point: 1 }
  - id: 10
    name: "store room door"
    position: [22.0, 10.0]
    radius_m: 1.5
    arrivals:
      - heading_deg: 0
        straight: { point: 5 }
        right: { goal: [21.0, 6.0], name: "store room" }
      - heading_deg: 180
        straight: { point: 4 }
        left: { goal: [21.0, 6.0], name: "store room" }
      - heading_deg: 90
        left: { point: 4 }
        right: { point: 5 }
