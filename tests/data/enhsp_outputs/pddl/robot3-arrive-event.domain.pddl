(define (domain robot3)
  (:requirements :typing :fluents :time :negative-preconditions)
  (:types waypoint)
  (:predicates (at ?w - waypoint) (moving ?from ?to - waypoint) (edge ?from ?to - waypoint) (visited ?w - waypoint) (idle))
  (:functions (dist ?from ?to - waypoint) (remaining) (counter) (tr) (step-len) (gain ?w - waypoint) (total-dist))
  (:action goto_waypoint
    :parameters (?from ?to - waypoint)
    :precondition (and (at ?from) (edge ?from ?to) (idle))
    :effect (and (not (at ?from)) (not (idle)) (moving ?from ?to) (assign (remaining) (dist ?from ?to))
                 (increase (total-dist) (dist ?from ?to))))
  (:process odometry
    :parameters (?from ?to - waypoint)
    :precondition (and (moving ?from ?to) (> (remaining) 0))
    :effect (and (decrease (remaining) (* #t 1.0)) (increase (counter) (* #t 1.0))))
  (:event belief_update
    :parameters (?from ?to - waypoint)
    :precondition (and (moving ?from ?to) (>= (counter) 0.999))
    :effect (and (assign (counter) 0) (assign (tr) (+ (* (tr) (gain ?to)) 0.01))))
  (:event arrive
    :parameters (?from ?to - waypoint)
    :precondition (and (moving ?from ?to) (<= (remaining) 0.0001))
    :effect (and (not (moving ?from ?to)) (at ?to) (idle) (visited ?to)))
)
