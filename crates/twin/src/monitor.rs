//! The workspace and actuator monitor: limit crossings become events with start, end, worst
//! value and limit.

use serde::Serialize;

/// What was crossed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BreachKind {
    /// A leg at (within 0.5 mm of) an end of its stroke.
    LegStroke,
    LegSpeed,
    LegForce,
    UniversalJoint,
    SphericalJoint,
    RailTravel,
    RailSpeed,
    RailForce,
    /// A hexapod DOF outside its Table I box.
    DofLimit,
    /// Measured pose away from the commanded setpoint.
    TrackingError,
    /// An actuator delivering a force far from what its servo commands (stall, lost drive).
    ActuatorFault,
    /// The setpoint generator did not take the MCA's latest command.
    CommandStale,
    /// Two colliders not joined by a joint touch or intersect.
    Collision,
}

impl BreachKind {
    /// Every kind, in declaration order (the bit order of a live state's breach flags).
    pub const ALL: [BreachKind; 13] = [
        BreachKind::LegStroke,
        BreachKind::LegSpeed,
        BreachKind::LegForce,
        BreachKind::UniversalJoint,
        BreachKind::SphericalJoint,
        BreachKind::RailTravel,
        BreachKind::RailSpeed,
        BreachKind::RailForce,
        BreachKind::DofLimit,
        BreachKind::TrackingError,
        BreachKind::ActuatorFault,
        BreachKind::CommandStale,
        BreachKind::Collision,
    ];

    pub fn name(self) -> &'static str {
        match self {
            BreachKind::LegStroke => "leg_stroke",
            BreachKind::LegSpeed => "leg_speed",
            BreachKind::LegForce => "leg_force",
            BreachKind::UniversalJoint => "universal_joint",
            BreachKind::SphericalJoint => "spherical_joint",
            BreachKind::RailTravel => "rail_travel",
            BreachKind::RailSpeed => "rail_speed",
            BreachKind::RailForce => "rail_force",
            BreachKind::DofLimit => "dof_limit",
            BreachKind::TrackingError => "tracking_error",
            BreachKind::ActuatorFault => "actuator_fault",
            BreachKind::CommandStale => "command_stale",
            BreachKind::Collision => "collision",
        }
    }

    /// The SI unit of an event's `worst` and `limit` for `element`: one quantity per event
    /// (a leg's stroke in actuator coordinates, a DOF's position, a joint's angle, …).
    pub fn unit(self, element: &str) -> &'static str {
        let angular = matches!(element, "roll" | "pitch" | "yaw");
        match self {
            BreachKind::LegStroke | BreachKind::RailTravel => "m",
            BreachKind::LegSpeed | BreachKind::RailSpeed => "m/s",
            BreachKind::LegForce | BreachKind::RailForce | BreachKind::ActuatorFault => "N",
            BreachKind::UniversalJoint | BreachKind::SphericalJoint => "rad",
            BreachKind::DofLimit | BreachKind::TrackingError if angular => "rad",
            BreachKind::DofLimit | BreachKind::TrackingError => "m",
            // the watchdog: the command's age; the setpoint generator: the largest difference
            // between the acceleration it took and the one the MCA sent, per DOF
            BreachKind::CommandStale if element == "watchdog" => "s",
            BreachKind::CommandStale if angular => "rad/s²",
            BreachKind::CommandStale => "m/s² or rad/s²",
            // penetration depth
            BreachKind::Collision => "m",
        }
    }
}

/// One crossing, from the physics step it began to the one it ended (`end_s` = `None` while
/// still active at the end of the run). `worst` and `limit` are the same quantity, in `unit`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    pub kind: BreachKind,
    pub element: String,
    pub start_s: f64,
    pub end_s: Option<f64>,
    pub worst: f64,
    pub limit: f64,
    /// SI unit of `worst` and `limit` ([`BreachKind::unit`]).
    pub unit: &'static str,
    /// Collisions: the world point (m) of the deepest contact when it was deepest.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub point_m: Option<[f64; 3]>,
}

/// An event closes once its condition has been clear this long, s: a quantity hovering at its
/// limit is one event, not one per physics step.
const CLEAR_FOR_S: f64 = 0.05;

/// Open events keyed by (kind, element); closed ones in order of their start.
#[derive(Debug, Default, Clone)]
pub struct Monitor {
    open: Vec<Event>,
    /// Last time each open event's condition held.
    last_seen_s: Vec<f64>,
    closed: Vec<Event>,
    flagged_this_step: Vec<usize>,
}

impl Monitor {
    /// Starts a new physics step: checks made during it refresh the open events.
    pub fn begin_step(&mut self) {
        self.flagged_this_step.clear();
    }

    /// Records that `element` is past `limit` at `value` during this step.
    pub fn flag(&mut self, t_s: f64, kind: BreachKind, element: &str, value: f64, limit: f64) {
        self.flag_at(t_s, kind, element, value, limit, None);
    }

    /// [`Monitor::flag`] with a location (collisions).
    pub fn flag_at(
        &mut self,
        t_s: f64,
        kind: BreachKind,
        element: &str,
        value: f64,
        limit: f64,
        point_m: Option<[f64; 3]>,
    ) {
        if let Some(i) = self
            .open
            .iter()
            .position(|e| e.kind == kind && e.element == element)
        {
            let e = &mut self.open[i];
            if value.abs() > e.worst.abs() {
                e.worst = value;
                if point_m.is_some() {
                    e.point_m = point_m;
                }
            }
            self.last_seen_s[i] = t_s;
            self.flagged_this_step.push(i);
        } else {
            self.open.push(Event {
                kind,
                element: element.to_string(),
                start_s: t_s,
                end_s: None,
                worst: value,
                limit,
                unit: kind.unit(element),
                point_m,
            });
            self.last_seen_s.push(t_s);
            self.flagged_this_step.push(self.open.len() - 1);
        }
    }

    /// Ends the step: open events clear for [`CLEAR_FOR_S`] close, at the last time they held.
    pub fn end_step(&mut self, t_s: f64) {
        let mut i = 0;
        while i < self.open.len() {
            if t_s - self.last_seen_s[i] < CLEAR_FOR_S {
                i += 1;
                continue;
            }
            let mut e = self.open.remove(i);
            e.end_s = Some(self.last_seen_s.remove(i));
            self.closed.push(e);
        }
    }

    /// The kinds of the events open now, as bits (bit `i`: [`BreachKind::ALL`]`[i]`).
    pub fn active_flags(&self) -> u32 {
        self.open.iter().fold(0, |bits, e| {
            let i = BreachKind::ALL
                .iter()
                .position(|k| *k == e.kind)
                .unwrap_or(0);
            bits | (1 << i)
        })
    }

    /// Every event so far, closed ones first, then the open ones.
    pub fn events(&self) -> Vec<Event> {
        let mut all = self.closed.clone();
        all.extend(self.open.iter().cloned());
        all.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
        all
    }

    pub fn has(&self, kind: BreachKind) -> bool {
        self.open.iter().chain(&self.closed).any(|e| e.kind == kind)
    }

    /// The first time an event of `kind` began, if any.
    pub fn first(&self, kind: BreachKind) -> Option<f64> {
        self.open
            .iter()
            .chain(&self.closed)
            .filter(|e| e.kind == kind)
            .map(|e| e.start_s)
            .reduce(f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_event_states_worst_and_limit_in_the_unit_of_its_element() {
        let mut m = Monitor::default();
        m.begin_step();
        m.flag(0.0, BreachKind::DofLimit, "pitch", 0.4, 0.35);
        m.flag(0.0, BreachKind::DofLimit, "x", 0.6, 0.5);
        m.flag(0.0, BreachKind::LegSpeed, "leg_1_actuator", 0.8, 0.7);
        m.flag(0.0, BreachKind::CommandStale, "watchdog", 0.2, 0.1);
        let units: Vec<_> = m.open.iter().map(|e| e.unit).collect();
        assert_eq!(units, ["rad", "m", "m/s", "s"]);
        for k in BreachKind::ALL {
            assert!(!k.unit("x").is_empty(), "{k:?}");
        }
    }
}
