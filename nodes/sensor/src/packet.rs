//! What every source's reader hands out, whatever the format: one call of
//! [`Aedat2Reader::next_packet`](crate::aedat2::Aedat2Reader::next_packet), the AEDAT 3.1 and
//! 4.0 readers' and the DV network client's gives a [`Packet`] of DVS events in jAER
//! coordinates, APS frames, IMU samples and special events.

use predator_messages::{ApsFrame, DvsEvent};

/// IMU scale: g per LSB of an accelerometer value.
pub(crate) const ACCEL_G_PER_LSB: f32 = 1.0 / 8192.0;
/// IMU scale: LSB per deg/s of a gyroscope value.
pub(crate) const GYRO_LSB_PER_DPS: f32 = 65.5;
/// IMU scale: LSB per °C of the temperature.
pub(crate) const TEMPERATURE_LSB_PER_C: f32 = 340.0;
/// IMU temperature at raw value 0, in °C.
pub(crate) const TEMPERATURE_OFFSET_C: f32 = 35.0;

/// One IMU sample (the DAVIS's MPU-6050 or 6150), in physical units.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImuSample {
    /// Sensor time in µs, unwrapped to 64 bits.
    pub t_us: i64,
    /// Acceleration along x, y, z in g (1/8192 g per LSB).
    pub accel_g: [f32; 3],
    /// Angular rate about x, y, z in deg/s (1/65.5 deg/s per LSB).
    pub gyro_dps: [f32; 3],
    /// Temperature in °C (raw / 340 + 35).
    pub temperature_c: f32,
}

impl ImuSample {
    /// The sample of the seven raw values in word order: ax, ay, az, temperature, gx, gy, gz.
    pub fn from_raw(t_us: i64, raw: [i16; 7]) -> Self {
        let f = |i: usize| f32::from(raw[i]);
        Self {
            t_us,
            accel_g: [
                f(0) * ACCEL_G_PER_LSB,
                f(1) * ACCEL_G_PER_LSB,
                f(2) * ACCEL_G_PER_LSB,
            ],
            gyro_dps: [
                f(4) / GYRO_LSB_PER_DPS,
                f(5) / GYRO_LSB_PER_DPS,
                f(6) / GYRO_LSB_PER_DPS,
            ],
            temperature_c: f(3) / TEMPERATURE_LSB_PER_C + TEMPERATURE_OFFSET_C,
        }
    }

    /// The nearest raw values in word order (ax, ay, az, temperature, gx, gy, gz), or the name
    /// and value of the first that does not fit 16 bits. Exact for a sample from
    /// [`Self::from_raw`].
    pub fn to_raw(&self) -> Result<[i16; 7], (&'static str, f32)> {
        const NAMES: [&str; 7] = [
            "accel_x",
            "accel_y",
            "accel_z",
            "temperature",
            "gyro_x",
            "gyro_y",
            "gyro_z",
        ];
        let values = [
            self.accel_g[0] / ACCEL_G_PER_LSB,
            self.accel_g[1] / ACCEL_G_PER_LSB,
            self.accel_g[2] / ACCEL_G_PER_LSB,
            (self.temperature_c - TEMPERATURE_OFFSET_C) * TEMPERATURE_LSB_PER_C,
            self.gyro_dps[0] * GYRO_LSB_PER_DPS,
            self.gyro_dps[1] * GYRO_LSB_PER_DPS,
            self.gyro_dps[2] * GYRO_LSB_PER_DPS,
        ];
        let mut raw = [0i16; 7];
        for (i, value) in values.into_iter().enumerate() {
            let rounded = value.round();
            if !(f32::from(i16::MIN)..=f32::from(i16::MAX)).contains(&rounded) {
                let original = [
                    self.accel_g[0],
                    self.accel_g[1],
                    self.accel_g[2],
                    self.temperature_c,
                    self.gyro_dps[0],
                    self.gyro_dps[1],
                    self.gyro_dps[2],
                ][i];
                return Err((NAMES[i], original));
            }
            raw[i] = rounded as i16;
        }
        Ok(raw)
    }
}

/// An external input (special) event: a DVS-type word with bit 10 set.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct SpecialEvent {
    /// Sensor time in µs, unwrapped to 64 bits.
    pub t_us: i64,
    /// The raw address word.
    pub address: u32,
}

/// The decoded content of a stretch of an AEDAT 2.0 body, in file order within each kind.
///
/// Reuse one packet across calls: [`crate::aedat2::Aedat2Reader::next_packet`] clears it first and keeps
/// the allocations (the boxes of frames it takes back are reused for later frames).
#[derive(Debug, Default)]
pub struct Packet {
    /// DVS events in jAER coordinates (origin lower-left).
    pub events: Vec<DvsEvent>,
    /// Completed APS frames, boxed: each is about 180 kB. At most one per packet, but up to
    /// [`MAX_FRAMES_PER_PACKET`](crate::aedat3::MAX_FRAMES_PER_PACKET) from AEDAT 3.1.
    pub frames: Vec<Box<ApsFrame>>,
    /// IMU samples.
    pub imu: Vec<ImuSample>,
    /// External input events.
    pub special: Vec<SpecialEvent>,
}

impl Packet {
    /// Empties every list, keeping the allocations.
    pub fn clear(&mut self) {
        self.events.clear();
        self.frames.clear();
        self.imu.clear();
        self.special.clear();
    }

    /// True when the packet holds nothing.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
            && self.frames.is_empty()
            && self.imu.is_empty()
            && self.special.is_empty()
    }

    /// Number of items counted against `max_events`: events, IMU samples and special events.
    pub(crate) fn items(&self) -> usize {
        self.events.len() + self.imu.len() + self.special.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imu_raw_round_trip_is_exact() {
        for raw in [
            [0i16; 7],
            [i16::MIN, -1, 1, i16::MAX, 12345, -32000, 7],
            [8192, -8192, 4096, -340, 655, -655, 1],
        ] {
            let sample = ImuSample::from_raw(5, raw);
            assert_eq!(sample.to_raw(), Ok(raw));
        }
        let sample = ImuSample::from_raw(0, [8192, 0, 0, 0, 655, 0, 0]);
        assert_eq!(sample.accel_g[0], 1.0);
        assert!((sample.gyro_dps[0] - 10.0).abs() < 1e-5);
        assert_eq!(sample.temperature_c, 35.0);
        let too_big = ImuSample {
            accel_g: [5.0, 0.0, 0.0],
            ..sample
        };
        assert_eq!(too_big.to_raw(), Err(("accel_x", 5.0)));
        let nan = ImuSample {
            gyro_dps: [0.0, f32::NAN, 0.0],
            ..sample
        };
        assert_eq!(nan.to_raw().unwrap_err().0, "gyro_y");
    }
}
