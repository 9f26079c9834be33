# An inspection tour of office_frames.yaml (the office whose door jambs carry landmarks, safe at
# k = 3): from room A, inspect one spot in each of rooms B, C and D and the hallway's east end, in
# any order, then end at the goal in room E (issue 27: visits, end).  Each visit needs the
# robot's pose certain to its own eta (trace of Sigma at the visit); the goal keeps
# planning.eta.  The planner chooses the order.
extends: office_frames
name: office_tour
visits:
  - {name: bench_b, x: 11.0, y: 4.5}         # room B, between its table and the cabinet
  - {name: hall_w, x: 6.5, y: 7.5}           # hallway, west
  - {name: hall_c, x: 16.0, y: 7.5}          # hallway, at room C's door
  - {name: shelf_e, x: 13.5, y: 11.0}        # room E, by the poster
end: goal
planning:
  horizon: 150        # steps of Delta = 1: the tour drives ~50 m
