//! The vehicle's sensor head: DVS and depth camera stepped together along the simulation.
//!
//! [`SensorSuite::step`] is called once per physics step with the new time, vehicle state and
//! world. Between the previous call and this one it renders as many DVS samples as the image
//! motion needs ([`super::rate`]), interpolating the vehicle's pose (linear position, slerped
//! attitude) and placing the gates exactly at each sample's time. An event batch is released
//! by the step whose sample reaches its end, so by default it comes out up to one render
//! interval late (at most 5 ms at the 200 Hz floor); `render.sample_at_batch_end = true` adds
//! a sample at every batch end to release each batch on time. When due, it also captures a
//! depth image. A step whose time does not advance, or whose time or state is not finite, is
//! skipped and counted; a gap between steps longer than twice the longest render interval
//! (and 1 s) is not followed: the events so far are released and both cameras start afresh
//! (counted as a gap; the batches' `seq` goes on, their times jump). Pure: no clock, no I/O;
//! the same seed, config and inputs give the same outputs.

use neuronav_protocol::depth::DepthImageHeader;

use super::batch::{EventBatcher, EventBatches};
use super::config::SensorsConfig;
use super::depth::DepthCamera;
use super::dvs::{DvsEmulator, DvsStats};
use super::model::CameraModel;
use super::rate::{CameraMotion, RenderRateConfig, image_motion};
use super::render::{RenderStats, Renderer};
use super::scene::Scene;
use crate::vehicle::VehicleState;
use crate::world::World;

/// Why a sensor suite could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorError {
    #[error("invalid sensors config: {0}")]
    Config(String),
}

/// What one step produced. Cleared and refilled by [`SensorSuite::step`]; empty most steps.
#[derive(Debug, Default)]
pub struct SensorOutputs {
    pub event_batches: EventBatches,
    pub depth: Option<(DepthImageHeader, Vec<u16>)>,
}

/// Counters for health reporting and benchmarks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SuiteStats {
    pub dvs_renders: u64,
    pub depth_frames: u64,
    pub batches: u64,
    pub events: u64,
    /// Steps ignored: time not after the previous step's, or a non-finite time or state.
    pub skipped_steps: u64,
    /// Gaps between steps longer than the suite follows (see [`SensorSuite::step`]): the
    /// sensors restarted after each.
    pub gaps: u64,
    pub dvs: DvsStats,
    pub render: RenderStats,
}

struct DvsHead {
    renderer: Renderer,
    emulator: DvsEmulator,
    batcher: EventBatcher,
    rate: RenderRateConfig,
}

/// DVS + depth camera.
pub struct SensorSuite {
    cfg: SensorsConfig,
    dvs_model: CameraModel,
    dvs: Option<DvsHead>,
    depth: Option<DepthCamera>,
    scene: Scene,
    prev: Option<(u64, VehicleState)>,
    t_render_us: u64,
    /// When the next DVS sample is due, µs.
    next_sample_us: u64,
    depth_next_us: u64,
    depth_spare: Vec<u16>,
    /// Longest gap between steps the sensors follow, µs.
    max_gap_us: u64,
    stats: SuiteStats,
}

impl std::fmt::Debug for SensorSuite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SensorSuite")
            .field("cfg", &self.cfg)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// Seconds → whole µs; `None` for a time that is not finite, negative or beyond ~10⁵ years.
fn to_us(t_s: f64) -> Option<u64> {
    (t_s.is_finite() && (0.0..4e12).contains(&t_s)).then(|| (t_s * 1e6).round() as u64)
}

fn state_is_finite(s: &VehicleState) -> bool {
    let q = s.att_frd_to_ned.quaternion();
    s.pos_ned.iter().chain(&s.vel_ned).chain(&s.omega_frd).chain(q.coords.iter()).all(|v| v.is_finite())
}

impl SensorSuite {
    pub fn new(cfg: &SensorsConfig, seed: u64) -> Result<Self, SensorError> {
        cfg.validate().map_err(SensorError::Config)?;
        let dvs_model = cfg.dvs.camera.model().map_err(SensorError::Config)?;
        let dvs = cfg.dvs.enabled.then(|| DvsHead {
            renderer: Renderer::new(dvs_model, cfg.dvs.render.bg_tolerance_px),
            emulator: DvsEmulator::new(
                cfg.dvs.model.resolve(),
                dvs_model.width,
                dvs_model.height,
                seed ^ 0xD75,
            ),
            batcher: EventBatcher::new(
                dvs_model.width as u16,
                dvs_model.height as u16,
                cfg.dvs.batch_span_us,
                0,
            ),
            rate: cfg.dvs.render,
        });
        let depth = match cfg.depth.enabled {
            true => Some(DepthCamera::new(&cfg.depth, seed ^ 0xDE97).map_err(SensorError::Config)?),
            false => None,
        };
        Ok(SensorSuite {
            cfg: cfg.clone(),
            dvs_model,
            dvs,
            depth,
            scene: Scene::default(),
            prev: None,
            t_render_us: 0,
            next_sample_us: 0,
            depth_next_us: 0,
            depth_spare: Vec::new(),
            // Twice the longest render interval the scheduler may pick, and at least 1 s.
            max_gap_us: (2e6 / cfg.dvs.render.min_rate_hz).max(1e6) as u64,
            stats: SuiteStats::default(),
        })
    }

    pub fn config(&self) -> &SensorsConfig {
        &self.cfg
    }

    /// The event camera's geometry (also for projecting truth into DVS pixels).
    pub fn dvs_model(&self) -> &CameraModel {
        &self.dvs_model
    }

    pub fn depth_model(&self) -> Option<&CameraModel> {
        self.depth.as_ref().map(|d| d.model())
    }

    pub fn stats(&self) -> SuiteStats {
        let mut s = self.stats;
        if let Some(h) = &self.dvs {
            s.dvs = h.emulator.stats();
            s.render = h.renderer.stats();
        }
        s
    }

    /// The last rendered DVS frame (log intensity and depth), if any.
    pub fn dvs_frame(&self) -> Option<&super::render::Frame> {
        self.dvs.as_ref().map(|h| h.renderer.frame())
    }

    /// Advances the sensors to `t_s` (non-decreasing between calls).
    pub fn step(&mut self, t_s: f64, state: &VehicleState, world: &World, out: &mut SensorOutputs) {
        if let Some(h) = &mut self.dvs {
            h.batcher.recycle(&mut out.event_batches);
        }
        if let Some((_, v)) = out.depth.take() {
            self.depth_spare = v;
        }
        let Some(t_us) = to_us(t_s).filter(|_| state_is_finite(state)) else {
            self.stats.skipped_steps += 1;
            return;
        };
        let (t_prev_us, prev_state) = match self.prev {
            Some((t, _)) if t_us <= t => {
                self.stats.skipped_steps += 1; // time did not advance
                return;
            }
            Some((t, _)) if t_us - t > self.max_gap_us => {
                // Not a motion the sensors can follow (the simulation was paused or reset):
                // the events so far go out, and both cameras start afresh here.
                self.stats.gaps += 1;
                self.restart(t_us, state, world, out);
                (t_us, *state)
            }
            Some((t, s)) => (t, s),
            None => {
                self.start(t_us, state, world);
                (t_us, *state)
            }
        };
        if let Some(h) = &mut self.dvs {
            // Render whenever the next sample time has been reached; samples need not fall on
            // physics steps (a slow scene is sampled less often than the physics runs). The
            // interval after a sample is set by the image speed at that sample, so steps
            // without a sample cost only this comparison.
            let frac = |t: u64| ((t as f64 - t_prev_us as f64) / (t_us - t_prev_us) as f64).clamp(0.0, 1.0);
            loop {
                let t_next = self.next_sample_us.max(t_prev_us);
                if t_next > t_us {
                    break;
                }
                let s_next = interpolate(&prev_state, state, frac(t_next));
                self.scene.update_from_world(world, t_next as f64 * 1e-6);
                let pose = self.dvs_model.pose_in_world(&s_next);
                h.renderer.render(&pose, &self.scene);
                let (frame, changed) = h.renderer.output();
                h.emulator.process(t_next, frame, changed, h.batcher.pending_mut());
                self.t_render_us = t_next;
                self.stats.dvs_renders += 1;
                self.next_sample_us =
                    next_sample_us(h, &self.dvs_model, &self.cfg, &s_next, &self.scene, t_next);
            }
            // A batch is complete once the emulator has been sampled up to its end.
            h.batcher.drain_complete(self.t_render_us, &mut out.event_batches);
            self.stats.batches += out.event_batches.len() as u64;
            self.stats.events += out.event_batches.iter().map(|b| b.1.len() as u64).sum::<u64>();
        }
        self.capture_depth_if_due(t_us, state, world, out);
        self.prev = Some((t_us, *state));
    }

    /// After a gap too long to follow: releases every event so far (the batch the last
    /// sample fell in included), then starts the cameras afresh at `t_us`, the batches'
    /// `seq` going on.
    fn restart(&mut self, t_us: u64, state: &VehicleState, world: &World, out: &mut SensorOutputs) {
        if let Some(h) = &mut self.dvs {
            let span_us = self.cfg.dvs.batch_span_us.max(1) as u64;
            h.batcher.drain_complete((self.t_render_us / span_us + 1) * span_us, &mut out.event_batches);
            h.emulator.restart();
        }
        self.start(t_us, state, world);
    }

    fn start(&mut self, t_us: u64, state: &VehicleState, world: &World) {
        self.scene.update_from_world(world, t_us as f64 * 1e-6);
        self.t_render_us = t_us;
        self.depth_next_us = t_us;
        if let Some(h) = &mut self.dvs {
            let pose = self.dvs_model.pose_in_world(state);
            h.renderer.render(&pose, &self.scene);
            let (frame, changed) = h.renderer.output();
            h.emulator.process(t_us, frame, changed, h.batcher.pending_mut());
            h.batcher.restart_at(t_us);
            self.stats.dvs_renders += 1;
            self.next_sample_us = next_sample_us(h, &self.dvs_model, &self.cfg, state, &self.scene, t_us);
        }
    }

    fn capture_depth_if_due(
        &mut self,
        t_us: u64,
        state: &VehicleState,
        world: &World,
        out: &mut SensorOutputs,
    ) {
        let Some(cam) = &mut self.depth else { return };
        if t_us < self.depth_next_us {
            return;
        }
        let period_us = (1e6 / self.cfg.depth.rate_hz).round().max(1.0) as u64;
        // The first capture time after `t_us` (frames missed by a long step are skipped).
        self.depth_next_us += ((t_us - self.depth_next_us) / period_us + 1) * period_us;
        self.scene.update_from_world(world, t_us as f64 * 1e-6);
        let pose = cam.model().pose_in_world(state);
        let mut buf = std::mem::take(&mut self.depth_spare);
        let header = cam.capture(t_us, &pose, &self.scene, &mut buf);
        out.depth = Some((header, buf));
        self.stats.depth_frames += 1;
    }
}

/// The time of the sample after one taken at `t_us` in state `s`: as much image motion later
/// as [`RenderRateConfig::interval_us`] allows (background and gates each), and no later than
/// the current batch's end when batches are to be released on time.
fn next_sample_us(
    h: &DvsHead,
    model: &CameraModel,
    cfg: &SensorsConfig,
    s: &VehicleState,
    scene: &Scene,
    t_us: u64,
) -> u64 {
    let motion = camera_motion(model, s);
    let image = image_motion(model, &motion, scene, h.renderer.frame());
    let mut t_next = t_us + h.rate.interval_us(&image);
    if h.rate.sample_at_batch_end {
        // Batches tile time at multiples of their span: the first boundary after `t_us`.
        let span_us = cfg.dvs.batch_span_us.max(1) as u64;
        t_next = t_next.min((t_us / span_us + 1) * span_us);
    }
    t_next
}

/// Vehicle state between `a` (frac 0) and `b` (frac 1): position and velocity linear,
/// attitude slerped, rates linear.
pub fn interpolate(a: &VehicleState, b: &VehicleState, frac: f64) -> VehicleState {
    if frac >= 1.0 {
        return *b;
    }
    let mut s = *b;
    s.pos_ned = a.pos_ned.lerp(&b.pos_ned, frac);
    s.vel_ned = a.vel_ned.lerp(&b.vel_ned, frac);
    s.omega_frd = a.omega_frd.lerp(&b.omega_frd, frac);
    s.att_frd_to_ned = a.att_frd_to_ned.try_slerp(&b.att_frd_to_ned, frac, 1e-9).unwrap_or(b.att_frd_to_ned);
    s
}

fn camera_motion(model: &CameraModel, s: &VehicleState) -> CameraMotion {
    let (pos_ned, q_cam_to_ned) = model.pose_in_world(s);
    let omega_ned = s.att_frd_to_ned * s.omega_frd;
    let lever_ned = s.att_frd_to_ned * model.offset_frd_m;
    CameraMotion {
        pos_ned,
        q_cam_to_ned,
        vel_ned: s.vel_ned + omega_ned.cross(&lever_ned),
        omega_cam: model.cam_to_frd().inverse() * s.omega_frd,
    }
}
