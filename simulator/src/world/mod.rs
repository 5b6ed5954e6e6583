//! The world the vehicle flies in: moving ring gates, the floor (`down = 0`) and walls.
//!
//! A pure core: `World` holds the configured solids and places the gates at the time it is
//! advanced to; it does no I/O and reads no clock. [`WorldConfig::validate`] keeps the solids
//! apart (rings clear of walls and of each other). Closest approach within a step is worked
//! out in [`sweep`]; contact, clearance and pass-through are judged in [`scoring`]; pixels
//! are the cameras' business.

pub mod gate;
pub mod geometry;
pub mod scoring;
pub mod sweep;
pub mod walls;

use serde::{Deserialize, Serialize};

pub use gate::{Direction, Gate, GateConfig, GateMotion};
pub use walls::{RoomConfig, Wall, WallConfig};

/// Why a world could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    #[error("invalid {field}: {reason}")]
    Invalid { field: String, reason: String },
}

/// Everything needed to build a [`World`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// The gates, flown in order.
    #[serde(default)]
    pub gates: Vec<GateConfig>,
    /// An optional room around the course.
    #[serde(default)]
    pub room: Option<RoomConfig>,
    /// Extra boxes.
    #[serde(default)]
    pub walls: Vec<WallConfig>,
    /// Seed from which every default texture seed is derived.
    #[serde(default)]
    pub texture_seed: u64,
}

impl WorldConfig {
    /// Checks ranges, that every gate's swept ring is clear of every wall and that the rings
    /// do not interpenetrate (see [`WorldConfig::check_gate_spacing`]).
    pub fn validate(&self) -> Result<(), WorldError> {
        if self.gates.len() > 64 {
            return Err(WorldError::Invalid {
                field: "gates".into(),
                reason: format!("at most 64 gates, got {}", self.gates.len()),
            });
        }
        for (i, g) in self.gates.iter().enumerate() {
            g.validate(i)?;
        }
        if let Some(room) = &self.room {
            room.validate()?;
        }
        for (i, w) in self.walls.iter().enumerate() {
            w.validate(i)?;
        }
        let walls = self.walls();
        for (i, g) in self.gates.iter().enumerate() {
            let swept = g.swept_box();
            if let Some(j) = walls.iter().position(|w| swept.overlaps(&w.aabb)) {
                let (lo, hi) = (swept.min_ned, swept.max_ned);
                return Err(WorldError::Invalid {
                    field: self.wall_field(j),
                    reason: format!(
                        "gate {i}'s ring sweeps North {}..{} m, East {}..{} m, height {}..{} m, \
                         which reaches into the {}",
                        lo.x,
                        hi.x,
                        lo.y,
                        hi.y,
                        -hi.z,
                        -lo.z,
                        self.wall_name(j)
                    ),
                });
            }
        }
        self.check_gate_spacing(0.0)
    }

    /// Gates whose rings sweep across the same East–Down extent must have their planes at
    /// least both tube radii plus `clearance_m` apart (so that their swept volumes are
    /// disjoint with `clearance_m` to spare); gates that never share that extent may stand
    /// at any depths. [`WorldConfig::validate`] asks for 0; a scenario asks for the vehicle's
    /// bounding diameter, so that it fits between two rings.
    pub fn check_gate_spacing(&self, clearance_m: f64) -> Result<(), WorldError> {
        self.check_pairs(
            |b, a| b.too_close_to(a, clearance_m),
            &format!(
                "whose ring sweeps across the same East–Down extent; their planes must be at least \
                 {{gap}} m apart (both tube radii + {clearance_m} m)"
            ),
        )
    }

    /// Gate planes must be at least both tube radii plus `clearance_m` apart, whatever the
    /// rings' positions across ([`GateConfig::too_close_on_course`]): a course is flown
    /// through one plane after the other. A scenario asks this with the vehicle's bounding
    /// diameter.
    pub fn check_course_spacing(&self, clearance_m: f64) -> Result<(), WorldError> {
        self.check_pairs(
            |b, a| b.too_close_on_course(a, clearance_m),
            &format!(
                "on a course through both, their planes must be at least {{gap}} m apart (both tube \
                 radii + {clearance_m} m), so that the vehicle can move from one ring to the other \
                 between them"
            ),
        )
    }

    /// The first pair of gates (later `b`, earlier `a`) for which `too_close(b, a)` gives the
    /// gap their planes would need, as an error naming the later gate's depth; `why` says
    /// what the rule is (`{gap}` stands for the gap).
    fn check_pairs(
        &self,
        too_close: impl Fn(&GateConfig, &GateConfig) -> Option<f64>,
        why: &str,
    ) -> Result<(), WorldError> {
        for (j, b) in self.gates.iter().enumerate() {
            for (i, a) in self.gates[..j].iter().enumerate() {
                if let Some(gap) = too_close(b, a) {
                    return Err(WorldError::Invalid {
                        field: format!("gates[{j}].depth_m"),
                        reason: format!(
                            "gate {j} at {} m is {} m from gate {i} at {} m, {}",
                            b.depth_m,
                            (b.depth_m - a.depth_m).abs(),
                            a.depth_m,
                            why.replace("{gap}", &gap.to_string())
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// North of the deepest gate plane (0 without gates).
    pub fn max_depth_m(&self) -> f64 {
        self.gates.iter().map(|g| g.depth_m).fold(0.0, f64::max)
    }

    /// Every wall of the world: the room's (north, south, east, west, ceiling), then the
    /// explicit boxes, with their texture seeds.
    pub fn walls(&self) -> Vec<Wall> {
        let mut walls = match &self.room {
            Some(room) => {
                room.walls(self.max_depth_m(), |i| derive_seed(self.texture_seed, ROOM_STREAM + i as u64))
            }
            None => Vec::new(),
        };
        walls.extend(
            self.walls
                .iter()
                .enumerate()
                .map(|(i, w)| w.wall(derive_seed(self.texture_seed, WALL_STREAM + i as u64))),
        );
        walls
    }

    fn room_walls(&self) -> usize {
        self.room.map_or(0, |r| if r.ceiling { 5 } else { 4 })
    }

    /// The setting that places wall `index` of [`WorldConfig::walls`], for error messages.
    pub fn wall_field(&self, index: usize) -> String {
        const ROOM: [&str; 5] = [
            "room.beyond_last_gate_m",
            "room.behind_start_m",
            "room.half_width_m",
            "room.half_width_m",
            "room.height_m",
        ];
        match index.checked_sub(self.room_walls()) {
            Some(i) => format!("walls[{i}]"),
            None => ROOM[index].into(),
        }
    }

    /// What wall `index` of [`WorldConfig::walls`] is, in words.
    pub fn wall_name(&self, index: usize) -> String {
        const ROOM: [&str; 5] =
            ["north room wall", "south room wall", "east room wall", "west room wall", "ceiling"];
        match index.checked_sub(self.room_walls()) {
            Some(i) => format!("box walls[{i}]"),
            None => ROOM[index].into(),
        }
    }
}

/// SplitMix64: a tiny, well-mixed hash for deriving independent seeds from one seed.
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Stream ids for [`derive_seed`]: the floor, then room walls, then explicit walls.
const FLOOR_STREAM: u64 = 1;
const ROOM_STREAM: u64 = 0x100;
const WALL_STREAM: u64 = 0x1000;

/// The world at one instant.
#[derive(Debug, Clone)]
pub struct World {
    gate_cfgs: Vec<GateConfig>,
    motions: Vec<GateMotion>,
    gates: Vec<Gate>,
    walls: Vec<Wall>,
    floor_texture_seed: u64,
    time_s: f64,
}

impl World {
    /// Builds the world at t = 0.
    pub fn new(cfg: &WorldConfig) -> Result<World, WorldError> {
        cfg.validate()?;
        let motions: Vec<GateMotion> = cfg.gates.iter().map(GateMotion::new).collect();
        let gates = cfg
            .gates
            .iter()
            .zip(&motions)
            .enumerate()
            .map(|(i, (g, m))| Gate::at(i as u32, g, m, 0.0))
            .collect();
        let walls = cfg.walls();
        Ok(World {
            gate_cfgs: cfg.gates.clone(),
            motions,
            gates,
            walls,
            floor_texture_seed: derive_seed(cfg.texture_seed, FLOOR_STREAM),
            time_s: 0.0,
        })
    }

    /// Places every gate where it is at `t_s` (exact; any order of calls, no accumulation).
    pub fn advance_to(&mut self, t_s: f64) {
        self.time_s = t_s;
        for (i, gate) in self.gates.iter_mut().enumerate() {
            *gate = Gate::at(i as u32, &self.gate_cfgs[i], &self.motions[i], t_s);
        }
    }

    /// Where gate `index` is (or was, or will be) at `t_s`, without moving the world.
    pub fn gate_at(&self, index: usize, t_s: f64) -> Option<Gate> {
        Some(Gate::at(index as u32, self.gate_cfgs.get(index)?, &self.motions[index], t_s))
    }

    /// The instants strictly between `t0_s` and `t1_s` at which gate `index` turns round at
    /// a bound, in order; between them it moves in a straight line.
    pub fn gate_turns_s(&self, index: usize, t0_s: f64, t1_s: f64) -> impl Iterator<Item = f64> + '_ {
        self.motions.get(index).into_iter().flat_map(move |m| m.turns_between(t0_s, t1_s))
    }

    /// The time the world was last advanced to, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    pub fn gates(&self) -> &[Gate] {
        &self.gates
    }

    pub fn gate_configs(&self) -> &[GateConfig] {
        &self.gate_cfgs
    }

    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// The floor's height in NED down, m: always 0 (the floor is the plane `down = 0`).
    pub fn floor_down_m(&self) -> f64 {
        0.0
    }

    /// Seed of the floor's texture.
    pub fn floor_texture_seed(&self) -> u64 {
        self.floor_texture_seed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn cfg() -> WorldConfig {
        WorldConfig {
            gates: vec![
                GateConfig::at_depth(4.0),
                GateConfig { direction: Direction::West, ..GateConfig::at_depth(7.0) },
            ],
            room: Some(RoomConfig::default()),
            walls: vec![WallConfig {
                min_ned: [2.0, 3.0, -1.0],
                max_ned: [2.5, 3.5, 0.0],
                texture_seed: Some(7),
            }],
            texture_seed: 42,
        }
    }

    #[test]
    fn gates_move_and_report_velocity() {
        let mut w = World::new(&cfg()).unwrap();
        assert_eq!(w.gates()[0].center_ned, Vector3::new(4.0, 0.0, -1.5));
        w.advance_to(1.0);
        let g = &w.gates()[0];
        assert!((g.center_ned - Vector3::new(4.0, 0.8, -1.5)).norm() < 1e-12);
        assert_eq!(g.vel_ned, Vector3::new(0.0, 0.8, 0.0));
        assert_eq!(w.gates()[1].vel_ned.y, -0.8);
        assert_eq!(w.gates()[1].id, 1);
        assert_eq!(w.gate_at(0, 1.0), Some(*g));
        assert_eq!(w.gate_at(2, 1.0), None);
        // Stepping forward in small steps and jumping land in the same place.
        let mut stepped = World::new(&cfg()).unwrap();
        for k in 1..=12_345 {
            stepped.advance_to(k as f64 * 1e-3);
        }
        let mut jumped = World::new(&cfg()).unwrap();
        jumped.advance_to(12.345);
        assert_eq!(stepped.gates(), jumped.gates());
    }

    #[test]
    fn walls_and_seeds_are_deterministic() {
        let a = World::new(&cfg()).unwrap();
        let b = World::new(&cfg()).unwrap();
        assert_eq!(a.walls(), b.walls());
        assert_eq!(a.walls().len(), 6);
        assert_eq!(a.walls()[5].texture_seed, 7);
        let seeds: std::collections::BTreeSet<u64> = a.walls().iter().map(|w| w.texture_seed).collect();
        assert_eq!(seeds.len(), 6, "texture seeds should differ");
        let other = World::new(&WorldConfig { texture_seed: 43, ..cfg() }).unwrap();
        assert_ne!(a.floor_texture_seed(), other.floor_texture_seed());
        assert_eq!(a.floor_down_m(), 0.0);
    }

    #[test]
    fn room_too_narrow_for_the_gate_is_rejected() {
        let mut c = cfg();
        c.room = Some(RoomConfig { half_width_m: 2.5, ..RoomConfig::default() });
        let err = World::new(&c).unwrap_err().to_string();
        assert!(err.contains("room.half_width_m"), "{err}");
    }

    #[test]
    fn a_ring_reaching_into_a_wall_is_rejected() {
        // The north wall 0.01 m beyond the deepest plane cuts the 0.05 m tube.
        let mut c = cfg();
        c.room = Some(RoomConfig { beyond_last_gate_m: 0.01, ..RoomConfig::default() });
        let err = World::new(&c).unwrap_err().to_string();
        assert!(err.contains("room.beyond_last_gate_m") && err.contains("north room wall"), "{err}");
        c.room = Some(RoomConfig { beyond_last_gate_m: 0.06, ..RoomConfig::default() });
        World::new(&c).unwrap();
        // A pillar in the gate's path: clear of it where the gate is at t = 0, but not of its sweep.
        let mut c = cfg();
        c.walls[0] = WallConfig { min_ned: [6.9, 2.5, -2.0], max_ned: [7.1, 3.0, 0.0], texture_seed: None };
        let err = World::new(&c).unwrap_err().to_string();
        assert!(err.contains("walls[0]") && err.contains("gate 1"), "{err}");
    }

    #[test]
    fn rings_sweeping_the_same_space_need_a_depth_gap() {
        let at = |depth_m, phase_m| GateConfig { speed_m_s: 0.0, phase_m, ..GateConfig::at_depth(depth_m) };
        let world = |gates| WorldConfig { gates, ..WorldConfig::default() };
        // The same plane, or 0.09 m apart: the 0.05 m tubes interpenetrate.
        for second in [4.0, 4.09] {
            let err = world(vec![at(4.0, 0.0), at(second, 0.5)]).validate().unwrap_err().to_string();
            assert!(err.contains("gates[1].depth_m"), "{err}");
        }
        world(vec![at(4.0, 0.0), at(4.2, 0.5)]).validate().unwrap();
        // Side by side, 1.81 m apart across East (1.8 m outer diameter): any depths.
        world(vec![at(4.0, -0.905), at(4.0, 0.905)]).validate().unwrap();
        // A scenario asks for room for the vehicle in between as well.
        let w = world(vec![at(4.0, 0.0), at(4.4, 0.0)]);
        let err = w.check_gate_spacing(0.4).unwrap_err().to_string();
        assert!(err.contains("gates[1].depth_m") && err.contains("0.5 m apart"), "{err}");
        world(vec![at(4.0, 0.0), at(4.5, 0.0)]).check_gate_spacing(0.4).unwrap();
    }

    #[test]
    fn a_course_needs_the_depth_gap_between_gates_side_by_side_too() {
        let at = |depth_m, phase_m| GateConfig { speed_m_s: 0.0, phase_m, ..GateConfig::at_depth(depth_m) };
        let world = |gates| WorldConfig { gates, ..WorldConfig::default() };
        // Side by side: valid solids, but no course (through one ring the vehicle crosses the
        // other's plane outside it), at one depth or a little apart.
        for second in [4.0, 4.3] {
            let w = world(vec![at(4.0, -0.905), at(second, 0.905)]);
            w.check_gate_spacing(0.4).unwrap();
            let err = w.check_course_spacing(0.4).unwrap_err().to_string();
            assert!(err.contains("gates[1].depth_m") && err.contains("0.5 m apart"), "{err}");
        }
        world(vec![at(4.0, -0.905), at(4.5, 0.905)]).check_course_spacing(0.4).unwrap();
        // In line it is the same rule as for solids.
        assert!(world(vec![at(4.0, 0.0), at(4.4, 0.0)]).check_course_spacing(0.4).is_err());
    }
}
