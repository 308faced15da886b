//! The paper's container and the base's drive: the analytic base plane and cylinder moving
//! with z(t) = A sin(2 pi f t), and the sequence of sines a drive is made of (a scene's
//! `[vibration]` and its `changes`, or a live view's controls).

/// The moving container: base plane and cylinder, analytic.
#[derive(Debug, Clone, PartialEq)]
pub struct Container {
    /// Inner radius of the cylinder, d0.
    pub radius: f64,
    /// Height of the cylinder above the base, d0.
    pub height: f64,
    /// The base's vertical motion.
    pub drive: Drive,
    /// Whether the cylinder moves with the base.
    pub wall_moves: bool,
}

impl Container {
    /// Base height z(t), d0.
    pub fn base_z(&self, t: f64) -> f64 {
        self.drive.z(t)
    }

    /// Base velocity dz/dt, d0/t0.
    pub fn base_vz(&self, t: f64) -> f64 {
        self.drive.vz(t)
    }

    /// Vertical velocity of the cylinder wall.
    pub fn wall_vz(&self, t: f64) -> f64 {
        if self.wall_moves {
            self.base_vz(t)
        } else {
            0.0
        }
    }

    /// Heights of the cylinder's bottom edge and rim, d0. A moving wall rides with the base
    /// (its rim `height` above it); a still one reaches from the base's lowest position, -A,
    /// so no grain finds a gap under it while the base is down, to its rim at `height`.
    pub fn wall_span(&self, t: f64) -> (f64, f64) {
        if self.wall_moves {
            let bottom = self.base_z(t);
            (bottom, bottom + self.height)
        } else {
            (-self.drive.largest_amplitude(), self.height)
        }
    }
}

/// One stretch of the base's sine motion: z = A sin(omega (t - start)) from `start` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSegment {
    /// When it takes over, t0 (a cycle start of the segment before, so z stays continuous).
    pub start: f64,
    /// Amplitude A, d0.
    pub amplitude: f64,
    /// Angular frequency 2 pi f, 1/t0.
    pub omega: f64,
}

/// The base's motion: the scene's sine, then each drive change (`vibration.changes`, or a
/// live view's control) from the cycle start it takes effect at.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    /// In order of start; the first starts at 0.
    segments: Vec<DriveSegment>,
}

impl Drive {
    /// The drive of `segments`, in order of start (the first starts at 0).
    pub fn of_segments(segments: Vec<DriveSegment>) -> Drive {
        assert!(
            segments.first().is_some_and(|s| s.start == 0.0),
            "a drive starts at t = 0"
        );
        Drive { segments }
    }

    /// One sine z = A sin(omega t) for all time.
    pub fn sine(amplitude: f64, omega: f64) -> Drive {
        Drive {
            segments: vec![DriveSegment {
                start: 0.0,
                amplitude,
                omega,
            }],
        }
    }

    /// A base that does not move.
    pub fn still() -> Drive {
        Drive {
            segments: vec![DriveSegment {
                start: 0.0,
                amplitude: 0.0,
                omega: 0.0,
            }],
        }
    }

    /// The segment in force at `t`.
    pub fn at(&self, t: f64) -> &DriveSegment {
        self.segments
            .iter()
            .rev()
            .find(|s| t >= s.start)
            .unwrap_or(&self.segments[0])
    }

    /// The segments, in order.
    pub fn segments(&self) -> &[DriveSegment] {
        &self.segments
    }

    /// Base height z(t) = A sin(omega (t - start)), d0.
    pub fn z(&self, t: f64) -> f64 {
        let s = self.at(t);
        s.amplitude * (s.omega * (t - s.start)).sin()
    }

    /// Base velocity dz/dt, d0/t0.
    pub fn vz(&self, t: f64) -> f64 {
        let s = self.at(t);
        s.amplitude * s.omega * (s.omega * (t - s.start)).cos()
    }

    /// The largest amplitude of any segment, d0 (a still wall reaches down that far).
    pub fn largest_amplitude(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| s.amplitude)
            .fold(0.0, f64::max)
    }

    /// The largest peak base speed A omega of any segment, d0/t0.
    pub fn peak_speed(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| s.amplitude * s.omega)
            .fold(0.0, f64::max)
    }

    /// The first cycle start of the segment in force at `t` that is not before `t`, t0: where
    /// a change asked for at `t` takes effect with z continuous.
    pub fn next_cycle_start(&self, t: f64) -> f64 {
        let s = self.at(t);
        if s.omega == 0.0 {
            return t;
        }
        let period = 2.0 * std::f64::consts::PI / s.omega;
        s.start + ((t - s.start) / period).ceil() * period
    }

    /// Adds a segment from `segment.start` on; a segment queued to start there or later
    /// (not yet in effect: a change asked for again before it began) is replaced.
    pub fn push(&mut self, segment: DriveSegment) {
        while self.segments.len() > 1
            && self
                .segments
                .last()
                .is_some_and(|s| s.start >= segment.start)
        {
            self.segments.pop();
        }
        debug_assert!(segment.start >= self.segments.last().map_or(0.0, |s| s.start));
        self.segments.push(segment);
    }
}
