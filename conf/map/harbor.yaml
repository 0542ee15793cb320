# A harbour basin on the northern coast, closed by two breakwaters with a 30-cell (150 m) entrance;
# the boat starts offshore in the south-east, passes an islet and berths behind a jetty.
name: harbor
start: [300.0, 30.0]
goal: [120.0, 262.0]
obstacles:
  # coast / quay along the north edge
  - [0, 290, 320, 320]
  # western breakwater: pier and arm
  - [80, 170, 90, 290]
  - [80, 170, 145, 180]
  # eastern breakwater: pier and arm
  - [230, 170, 240, 290]
  - [175, 170, 240, 180]
  # a jetty inside the basin
  - [100, 235, 150, 245]
  # islets offshore
  - [130, 80, 175, 115]
  - [250, 60, 285, 95]
