# Decision points of office.yaml: drafted by `decisions draft maps/office.yaml` from the map's
# free space (docs/your-building.md), then completed by hand: the names of the ten points and
# the three rooms filled in where the draft wrote FILL IN; nothing else changed.
# Headings in degrees, map frame: 0 east, 90 north, 180 west, -90 south.
map: office.yaml
points:
  - id: 1
    name: "south-west corner"
    position: [7.18, 3.23]
    radius_m: 1.5
    arrivals:
      - heading_deg: 176
        straight: { point: 4 }
        right: { point: 4 }
      - heading_deg: -90
        straight: { point: 2 }
        left: { point: 2 }
  - id: 2
    name: "office A door"
    position: [11.48, 2.94]
    radius_m: 1.5
    arrivals:
      - heading_deg: -4
        straight: { point: 3 }
        left: { goal: [11.48, 5.93], name: "office A" }
      - heading_deg: -90
        left: { point: 3 }
        right: { point: 1 }
      - heading_deg: 180
        straight: { point: 1 }
        right: { goal: [11.48, 5.93], name: "office A" }
  - id: 3
    name: "south-east corner"
    position: [22.98, 2.98]
    radius_m: 1.5
    arrivals:
      - heading_deg: 0
        straight: { point: 7 }
        left: { point: 7 }
      - heading_deg: -90
        straight: { point: 2 }
        right: { point: 2 }
  - id: 4
    name: "lobby junction"
    position: [7.17, 9.03]
    radius_m: 2.0
    arrivals:
      - heading_deg: 90
        straight: { point: 8 }
        left: { goal: [3.53, 9.03], name: "lobby" }
        right: { point: 5 }
      - heading_deg: 180
        straight: { goal: [3.53, 9.03], name: "lobby" }
        left: { point: 1 }
        right: { point: 8 }
      - heading_deg: -93
        straight: { point: 1 }
        left: { point: 5 }
        right: { goal: [3.53, 9.03], name: "lobby" }
      - heading_deg: 0
        straight: { point: 5 }
        left: { point: 8 }
        right: { point: 1 }
  - id: 5
    name: "link junction"
    position: [14.88, 9.04]
    radius_m: 2.0
    arrivals:
      - heading_deg: 0
        straight: { point: 6 }
        left: { point: 9 }
      - heading_deg: 180
        straight: { point: 4 }
        right: { point: 9 }
      - heading_deg: -90
        left: { point: 6 }
        right: { point: 4 }
  - id: 6
    name: "office B door"
    position: [18.98, 9.04]
    radius_m: 1.5
    arrivals:
      - heading_deg: 180
        straight: { point: 5 }
        right: { goal: [18.98, 12.03], name: "office B" }
      - heading_deg: 0
        straight: { point: 7 }
        left: { goal: [18.98, 12.03], name: "office B" }
      - heading_deg: -90
        left: { point: 7 }
        right: { point: 5 }
  - id: 7
    name: "east junction"
    position: [22.96, 9.03]
    radius_m: 2.0
    arrivals:
      - heading_deg: 0
        left: { point: 10 }
        right: { point: 3 }
      - heading_deg: -90
        straight: { point: 3 }
        right: { point: 6 }
      - heading_deg: 90
        straight: { point: 10 }
        left: { point: 6 }
  - id: 8
    name: "north-west corner"
    position: [7.48, 15.08]
    radius_m: 1.5
    arrivals:
      - heading_deg: 87
        straight: { point: 9 }
        right: { point: 9 }
      - heading_deg: 180
        straight: { point: 4 }
        left: { point: 4 }
  - id: 9
    name: "north junction"
    position: [14.88, 15.06]
    radius_m: 2.0
    arrivals:
      - heading_deg: 180
        straight: { point: 8 }
        left: { point: 5 }
      - heading_deg: 90
        left: { point: 8 }
        right: { point: 10 }
      - heading_deg: 0
        straight: { point: 10 }
        right: { point: 5 }
  - id: 10
    name: "north-east corner"
    position: [22.93, 15.08]
    radius_m: 1.5
    arrivals:
      - heading_deg: 90
        straight: { point: 9 }
        left: { point: 9 }
      - heading_deg: 0
        straight: { point: 7 }
        right: { point: 7 }
