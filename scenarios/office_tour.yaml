# An inspection tour of office_frames.yaml (the office whose door jambs carry landmarks, safe at
# k = 3): from room A, inspect one spot in each of rooms B, C and D and the hallway's east end, in
# any order, then end at the goal in room E (issue 27: visits, end).  Each visit needs the
# robot's pose certain to its own eta (trace of Sigma at the visit); the goal keeps
# planning.eta.  The planner chooses the order.
extends: office_frames
name: office_tour
visits:
  - {name: bench_b, x: 8.5, y: 4.5, eta: 0.35}        # room B, west of its table
  - {name: rack_c, x: 17.0, y: 3.0, eta: 0.4}         # room C
  - {name: desk_d, x: 6.0, y: 12.0, eta: 0.35}        # room D, east of the desk
  - {name: hall_e, x: 18.5, y: 7.5}                   # hallway, east end (eta: planning.eta)
end: goal
