(define (domain robot3)
  (:requirements :typing :fluents :time :negative-preconditions)
  (:types waypoint)
  (:predicates (at ?w - waypoint) (edge ?from ?to - waypoint) (arrived ?w - waypoint))
  (:functions (dist ?from ?to - waypoint) (remaining) (counter) (tr) (gain ?w - waypoint))
  (:action goto_waypoint
    :parameters (?from ?to - waypoint)
    :precondition (and (at ?from) (edge ?from ?to) (<= (remaining) 0))
    :effect (and (not (at ?from)) (at ?to) (assign (remaining) (dist ?from ?to))))
  (:process odometry
    :parameters ()
    :precondition (and (> (remaining) 0))
    :effect (and (decrease (remaining) (* #t 1.0)) (increase (counter) (* #t 1.0))))
  (:event arrive :parameters (?w - waypoint) :precondition (and (at ?w) (<= (remaining) 0) (not (arrived ?w))) :effect (and (arrived ?w)))
  (:event belief_update
    :parameters (?w - waypoint)
    :precondition (and (at ?w) (>= (counter) 0.999))
    :effect (and (assign (counter) 0) (assign (tr) (+ (* (tr) (gain ?w)) 0.01))))
)
