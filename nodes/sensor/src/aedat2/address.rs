//! The DAVIS address word of jAER (DAVIS240 and DAVIS346), as constants and small encoders.
//!
//! | bits   | DVS event (bit 31 = 0)              | APS read (bit 31 = 1)                         |
//! |--------|-------------------------------------|-----------------------------------------------|
//! | 30..22 | y (9 bits)                          | y                                             |
//! | 21..12 | x (10 bits), mirrored: jAER x = width - 1 - raw | x, as jAER shows it               |
//! | 11     | polarity, 1 = ON                    | readout type (11..10): 0 reset, 1 signal, 3 IMU |
//! | 10     | 1 = external input / special event  | (part of the readout type)                    |
//! | 9..0   | unused                              | 10-bit ADC value                              |
//!
//! An IMU word has `(addr & 0x80000C00) == 0x80000C00`, the sample kind in bits 30..28 and a
//! signed 16-bit value in bits 27..12.

/// Bit 31: set for APS reads and IMU words, clear for DVS and special events.
pub const APS_FLAG: u32 = 0x8000_0000;
/// Position of the 9-bit y field.
pub const Y_SHIFT: u32 = 22;
/// Mask of the y field after shifting.
pub const Y_BITS: u32 = 0x1FF;
/// Position of the 10-bit x field.
pub const X_SHIFT: u32 = 12;
/// Mask of the x field after shifting.
pub const X_BITS: u32 = 0x3FF;
/// DVS polarity bit: set for ON.
pub const POLARITY_BIT: u32 = 1 << 11;
/// Bit 10 of a word with bit 31 clear: an external input (special) event.
pub const SPECIAL_BIT: u32 = 1 << 10;
/// Position of the 2-bit APS readout type.
pub const READOUT_SHIFT: u32 = 10;
/// APS readout type: reset read.
pub const READOUT_RESET: u32 = 0;
/// APS readout type: signal read.
pub const READOUT_SIGNAL: u32 = 1;
/// Mask of the APS ADC value.
pub const ADC_BITS: u32 = 0x3FF;
/// Largest APS ADC value.
pub const ADC_MAX: u16 = 0x3FF;
/// An IMU word has all of these bits set.
pub const IMU_MASK: u32 = 0x8000_0C00;
/// Position of the 3-bit IMU sample kind.
pub const IMU_KIND_SHIFT: u32 = 28;
/// Position of the signed 16-bit IMU value.
pub const IMU_VALUE_SHIFT: u32 = 12;
/// Number of words of one IMU sample.
pub const IMU_WORDS: usize = 7;

/// The raw x field of a word.
pub fn raw_x(addr: u32) -> u16 {
    ((addr >> X_SHIFT) & X_BITS) as u16
}

/// The raw y field of a word.
pub fn raw_y(addr: u32) -> u16 {
    ((addr >> Y_SHIFT) & Y_BITS) as u16
}

/// True for an IMU word.
pub fn is_imu(addr: u32) -> bool {
    addr & IMU_MASK == IMU_MASK
}

/// The DVS event word for raw coordinates (`raw_x = width - 1 - x` in jAER coordinates).
///
/// Fields are masked to their widths.
pub fn dvs_word(raw_x: u16, raw_y: u16, on: bool) -> u32 {
    ((u32::from(raw_y) & Y_BITS) << Y_SHIFT)
        | ((u32::from(raw_x) & X_BITS) << X_SHIFT)
        | if on { POLARITY_BIT } else { 0 }
}

/// The APS read word for pixel `(x, y)` (APS coordinates are not mirrored), readout type
/// [`READOUT_RESET`] or [`READOUT_SIGNAL`], and a 10-bit ADC value.
///
/// Fields are masked to their widths.
pub fn aps_word(x: u16, y: u16, readout: u32, adc: u16) -> u32 {
    APS_FLAG
        | ((u32::from(y) & Y_BITS) << Y_SHIFT)
        | ((u32::from(x) & X_BITS) << X_SHIFT)
        | ((readout & 0b11) << READOUT_SHIFT)
        | (u32::from(adc) & ADC_BITS)
}

/// The IMU word of sample kind `kind` (0..=6: ax, ay, az, temperature, gx, gy, gz) and `value`.
pub fn imu_word(kind: u8, value: i16) -> u32 {
    IMU_MASK
        | ((u32::from(kind) & 0b111) << IMU_KIND_SHIFT)
        | (u32::from(value as u16) << IMU_VALUE_SHIFT)
}

/// The sample kind (0..=7) of an IMU word.
pub fn imu_kind(addr: u32) -> u8 {
    ((addr >> IMU_KIND_SHIFT) & 0b111) as u8
}

/// The signed 16-bit value of an IMU word.
pub fn imu_value(addr: u32) -> i16 {
    ((addr >> IMU_VALUE_SHIFT) & 0xFFFF) as u16 as i16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip() {
        let w = dvs_word(239, 179, true);
        assert_eq!(
            (raw_x(w), raw_y(w), w & POLARITY_BIT != 0, w & APS_FLAG),
            (239, 179, true, 0)
        );
        let a = aps_word(345, 259, READOUT_SIGNAL, 1023);
        assert_eq!(
            (raw_x(a), raw_y(a), (a >> READOUT_SHIFT) & 3, a & ADC_BITS),
            (345, 259, 1, 1023)
        );
        assert!(!is_imu(a));
        for kind in 0..7 {
            let i = imu_word(kind, -12345);
            assert!(is_imu(i));
            assert_eq!((imu_kind(i), imu_value(i)), (kind, -12345));
        }
    }

    #[test]
    fn first_byte_of_dvs_event_is_hash_for_y_140_to_143() {
        for y in 0..180u16 {
            let first = dvs_word(0, y, false).to_be_bytes()[0];
            assert_eq!(first == b'#', (140..=143).contains(&y), "y = {y}");
        }
    }
}
