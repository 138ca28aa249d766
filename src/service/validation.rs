//! Validation and decoding of requests before anything touches the store or the model: episode
//! ids, instructions, and observations (camera set, image encoding/size/channels, state
//! dtype/shape/finiteness). Every error names the offending field and the expected value, so a
//! client author can fix the call from the message alone.

use std::collections::hash_map::DefaultHasher;
use std::hash::Hasher;
use std::io::Cursor;

use image::{ColorType, DynamicImage, ImageDecoder, ImageFormat, ImageReader, Limits};

use crate::model::config::CameraSpec;
use crate::model::policy::Rgb8Image;
use crate::proto::v1::{DType, Image, ImageEncoding, Observation, Tensor};

/// Longest accepted episode id, in bytes. Ids travel in every Act call and in logs.
pub const MAX_EPISODE_ID_BYTES: usize = 128;
/// Longest accepted instruction, in bytes (far above any tokenizer context of the model).
pub const MAX_INSTRUCTION_BYTES: usize = 4096;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValidationError {
    #[error("{field} is required")]
    Missing { field: &'static str },
    #[error("episode_id is {len} bytes; expected 1 to {max} bytes")]
    EpisodeIdLength { len: usize, max: usize },
    #[error("episode_id contains a control character at byte {at}; expected printable text")]
    EpisodeIdCharacters { at: usize },
    #[error("instruction is empty; expected a non-empty task description")]
    EmptyInstruction,
    #[error("instruction is {len} bytes; expected at most {max}")]
    InstructionTooLong { len: usize, max: usize },
    #[error("observation.images has no camera {name:?}; expected cameras {expected:?}")]
    MissingCamera { name: String, expected: Vec<String> },
    #[error("observation.images has unknown camera {name:?}; expected cameras {expected:?}")]
    UnexpectedCamera { name: String, expected: Vec<String> },
    #[error("observation.images[{camera:?}].encoding is {got}; expected RAW_RGB8, PNG or JPEG")]
    Encoding { camera: String, got: String },
    #[error("observation.images[{camera:?}] is {got_h}x{got_w} (height x width); expected {want_h}x{want_w}")]
    ImageSize {
        camera: String,
        got_h: u32,
        got_w: u32,
        want_h: u32,
        want_w: u32,
    },
    #[error("observation.images[{camera:?}].data has {got} bytes; expected {expected} ({h}x{w}x3 RGB8){hint}")]
    RawLength {
        camera: String,
        got: usize,
        expected: usize,
        h: u32,
        w: u32,
        hint: String,
    },
    #[error("observation.images[{camera:?}] has {got}; expected 3 channels of 8 bits (RGB8)")]
    Channels { camera: String, got: String },
    #[error("observation.images[{camera:?}].data is not a valid {encoding}: {message}")]
    Undecodable {
        camera: String,
        encoding: &'static str,
        message: String,
    },
    #[error("observation.state.dtype is {got}; expected FLOAT32 (or FLOAT64)")]
    StateDtype { got: String },
    #[error("observation.state.shape is {got:?}; expected [{expected}]")]
    StateShape { got: Vec<i64>, expected: usize },
    #[error("observation.state.data has {got} bytes; expected {expected} ({dim} x {dtype})")]
    StateLength {
        got: usize,
        expected: usize,
        dim: usize,
        dtype: &'static str,
    },
    #[error(
        "observation.state[{index}] is {value:?}; expected a finite number (within float32 range)"
    )]
    NonFinite { index: usize, value: f64 },
}

pub fn validate_episode_id(id: &str) -> Result<(), ValidationError> {
    if id.is_empty() || id.len() > MAX_EPISODE_ID_BYTES {
        return Err(ValidationError::EpisodeIdLength {
            len: id.len(),
            max: MAX_EPISODE_ID_BYTES,
        });
    }
    if let Some((at, _)) = id.char_indices().find(|(_, c)| c.is_control()) {
        return Err(ValidationError::EpisodeIdCharacters { at });
    }
    Ok(())
}

/// Returns the instruction trimmed; the tokenizer then decides about its words.
pub fn validate_instruction(instruction: &str) -> Result<&str, ValidationError> {
    if instruction.len() > MAX_INSTRUCTION_BYTES {
        return Err(ValidationError::InstructionTooLong {
            len: instruction.len(),
            max: MAX_INSTRUCTION_BYTES,
        });
    }
    let trimmed = instruction.trim();
    if trimmed.is_empty() {
        return Err(ValidationError::EmptyInstruction);
    }
    Ok(trimmed)
}

/// What an observation must look like: the checkpoint's cameras and state width.
#[derive(Debug, Clone)]
pub struct ObservationSpec {
    pub cameras: Vec<CameraSpec>,
    pub state_dim: usize,
}

/// A validated observation, in the policy's camera order.
#[derive(Debug, Clone)]
pub struct DecodedObservation {
    pub images: Vec<Rgb8Image>,
    pub state: Vec<f32>,
    /// Digest of the decoded pixels and state: a retry of a step is recognised by content, so
    /// the same frame re-sent as PNG instead of raw bytes still counts as the same observation.
    pub digest: ObservationDigest,
}

/// 128-bit content digest (two independently keyed SipHash passes). Not a security boundary:
/// it only tells one client's retry from its own next frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ObservationDigest(pub u64, pub u64);

impl ObservationSpec {
    fn camera_names(&self) -> Vec<String> {
        self.cameras.iter().map(|c| c.name.clone()).collect()
    }

    pub fn decode(
        &self,
        observation: Option<&Observation>,
    ) -> Result<DecodedObservation, ValidationError> {
        let obs = observation.ok_or(ValidationError::Missing {
            field: "observation",
        })?;
        if let Some(name) = obs
            .images
            .keys()
            .find(|k| !self.cameras.iter().any(|c| &c.name == *k))
        {
            return Err(ValidationError::UnexpectedCamera {
                name: name.clone(),
                expected: self.camera_names(),
            });
        }
        let mut images = Vec::with_capacity(self.cameras.len());
        for cam in &self.cameras {
            let img = obs
                .images
                .get(&cam.name)
                .ok_or_else(|| ValidationError::MissingCamera {
                    name: cam.name.clone(),
                    expected: self.camera_names(),
                })?;
            images.push(decode_image(cam, img)?);
        }
        let state = decode_state(obs.state.as_ref(), self.state_dim)?;
        let digest = digest(&images, &state);
        Ok(DecodedObservation {
            images,
            state,
            digest,
        })
    }
}

fn digest(images: &[Rgb8Image], state: &[f32]) -> ObservationDigest {
    let mut a = DefaultHasher::new();
    let mut b = DefaultHasher::new();
    b.write_u64(0x9e37_79b9_7f4a_7c15);
    for h in [&mut a, &mut b] {
        for img in images {
            h.write_u32(img.height);
            h.write_u32(img.width);
            h.write(&img.data);
        }
        for v in state {
            h.write_u32(v.to_bits());
        }
    }
    ObservationDigest(a.finish(), b.finish())
}

fn encoding_name(value: i32) -> String {
    match ImageEncoding::try_from(value) {
        Ok(e) => e.as_str_name().to_string(),
        Err(_) => format!("unknown value {value}"),
    }
}

pub fn decode_image(cam: &CameraSpec, img: &Image) -> Result<Rgb8Image, ValidationError> {
    let size_error = |got_h, got_w| ValidationError::ImageSize {
        camera: cam.name.clone(),
        got_h,
        got_w,
        want_h: cam.height,
        want_w: cam.width,
    };
    let format = match ImageEncoding::try_from(img.encoding) {
        Ok(ImageEncoding::RawRgb8) => {
            if img.height != cam.height || img.width != cam.width {
                return Err(size_error(img.height, img.width));
            }
            let pixels = cam.height as usize * cam.width as usize;
            let expected = pixels * 3;
            if img.data.len() != expected {
                let hint = if pixels > 0 && img.data.len() == pixels * 4 {
                    "; got 4 bytes per pixel, send RGB without alpha".to_string()
                } else if pixels > 0 && img.data.len() == pixels {
                    "; got 1 byte per pixel, send RGB, not grayscale".to_string()
                } else {
                    String::new()
                };
                return Err(ValidationError::RawLength {
                    camera: cam.name.clone(),
                    got: img.data.len(),
                    expected,
                    h: cam.height,
                    w: cam.width,
                    hint,
                });
            }
            return Ok(Rgb8Image {
                height: cam.height,
                width: cam.width,
                data: img.data.clone(),
            });
        }
        Ok(ImageEncoding::Png) => ImageFormat::Png,
        Ok(ImageEncoding::Jpeg) => ImageFormat::Jpeg,
        Ok(ImageEncoding::Unspecified) | Err(_) => {
            return Err(ValidationError::Encoding {
                camera: cam.name.clone(),
                got: encoding_name(img.encoding),
            })
        }
    };
    let encoding = if format == ImageFormat::Png {
        "PNG"
    } else {
        "JPEG"
    };
    let undecodable = |e: image::ImageError| ValidationError::Undecodable {
        camera: cam.name.clone(),
        encoding,
        message: e.to_string(),
    };
    let mut reader = ImageReader::with_format(Cursor::new(img.data.as_slice()), format);
    // A decompression bomb fails here, before its pixels are allocated: the expected frame is
    // at most a few MiB.
    let mut limits = Limits::default();
    limits.max_alloc = Some((cam.height as u64 * cam.width as u64 * 4).max(1 << 20) * 4);
    reader.limits(limits);
    let decoder = reader.into_decoder().map_err(undecodable)?;
    let (w, h) = decoder.dimensions();
    if h != cam.height || w != cam.width {
        return Err(size_error(h, w));
    }
    // Header fields are optional for compressed images but must agree when given.
    if (img.height != 0 && img.height != h) || (img.width != 0 && img.width != w) {
        return Err(ValidationError::ImageSize {
            camera: cam.name.clone(),
            got_h: img.height,
            got_w: img.width,
            want_h: h,
            want_w: w,
        });
    }
    let color = decoder.color_type();
    if color != ColorType::Rgb8 {
        return Err(ValidationError::Channels {
            camera: cam.name.clone(),
            got: describe_color(color),
        });
    }
    let rgb = DynamicImage::from_decoder(decoder)
        .map_err(undecodable)?
        .into_rgb8();
    Ok(Rgb8Image {
        height: h,
        width: w,
        data: rgb.into_raw(),
    })
}

fn describe_color(c: ColorType) -> String {
    format!(
        "{} channels of {} bits ({c:?})",
        c.channel_count(),
        c.bits_per_pixel() / c.channel_count() as u16
    )
}

pub fn decode_state(state: Option<&Tensor>, dim: usize) -> Result<Vec<f32>, ValidationError> {
    let t = state.ok_or(ValidationError::Missing {
        field: "observation.state",
    })?;
    let dtype = DType::try_from(t.dtype);
    let (width, name) = match dtype {
        Ok(DType::Float32) => (4, "FLOAT32"),
        Ok(DType::Float64) => (8, "FLOAT64"),
        Ok(other) => {
            return Err(ValidationError::StateDtype {
                got: other.as_str_name().to_string(),
            })
        }
        Err(_) => {
            return Err(ValidationError::StateDtype {
                got: format!("unknown value {}", t.dtype),
            })
        }
    };
    if t.shape.len() != 1 || t.shape[0] != dim as i64 {
        return Err(ValidationError::StateShape {
            got: t.shape.clone(),
            expected: dim,
        });
    }
    if t.data.len() != dim * width {
        return Err(ValidationError::StateLength {
            got: t.data.len(),
            expected: dim * width,
            dim,
            dtype: name,
        });
    }
    let values: Vec<f64> = if width == 4 {
        t.data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
            .collect()
    } else {
        t.data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect()
    };
    let mut out = Vec::with_capacity(dim);
    for (index, v) in values.into_iter().enumerate() {
        // A finite f64 beyond f32's range would become Inf after the cast: reject it too.
        let f = v as f32;
        if !v.is_finite() || !f.is_finite() {
            return Err(ValidationError::NonFinite { index, value: v });
        }
        out.push(f);
    }
    Ok(out)
}

/// Encodes actions `[horizon, dim]` as the contract's little-endian FLOAT32 tensor.
pub fn actions_tensor(actions: &[f32], horizon: usize, dim: usize) -> Tensor {
    let mut data = Vec::with_capacity(actions.len() * 4);
    for v in actions {
        data.extend_from_slice(&v.to_le_bytes());
    }
    Tensor {
        dtype: DType::Float32 as i32,
        shape: vec![horizon as i64, dim as i64],
        data,
    }
}

/// Builds the contract's FLOAT32 state tensor (for clients and tests).
pub fn state_tensor(state: &[f32]) -> Tensor {
    let mut t = actions_tensor(state, state.len(), 1);
    t.shape = vec![state.len() as i64];
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn spec() -> ObservationSpec {
        ObservationSpec {
            cameras: vec![
                CameraSpec {
                    name: "table".into(),
                    height: 4,
                    width: 6,
                },
                CameraSpec {
                    name: "wrist".into(),
                    height: 4,
                    width: 6,
                },
            ],
            state_dim: 3,
        }
    }

    fn raw(h: u32, w: u32, fill: u8) -> Image {
        Image {
            encoding: ImageEncoding::RawRgb8 as i32,
            height: h,
            width: w,
            data: vec![fill; (h * w * 3) as usize],
        }
    }

    fn encoded(img: DynamicImage, format: ImageFormat, enc: ImageEncoding) -> Image {
        let mut buf = Cursor::new(Vec::new());
        img.write_to(&mut buf, format).unwrap();
        Image {
            encoding: enc as i32,
            height: 0,
            width: 0,
            data: buf.into_inner(),
        }
    }

    fn obs(images: Vec<(&str, Image)>, state: Option<Tensor>) -> Observation {
        Observation {
            images: images
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect::<HashMap<_, _>>(),
            state,
        }
    }

    fn good() -> Observation {
        obs(
            vec![("table", raw(4, 6, 1)), ("wrist", raw(4, 6, 2))],
            Some(state_tensor(&[0.1, 0.2, 0.3])),
        )
    }

    #[test]
    fn good_observation_decodes_in_camera_order() {
        let d = spec().decode(Some(&good())).unwrap();
        assert_eq!(d.images.len(), 2);
        assert_eq!(d.images[0].data[0], 1);
        assert_eq!(d.images[1].data[0], 2);
        assert_eq!(d.state, vec![0.1, 0.2, 0.3]);
    }

    #[test]
    fn png_and_raw_of_the_same_frame_have_the_same_digest() {
        let raw_obs = good();
        let mut png_obs = good();
        let pixels = image::RgbImage::from_raw(6, 4, vec![1; 72]).unwrap();
        png_obs.images.insert(
            "table".into(),
            encoded(
                DynamicImage::ImageRgb8(pixels),
                ImageFormat::Png,
                ImageEncoding::Png,
            ),
        );
        let a = spec().decode(Some(&raw_obs)).unwrap();
        let b = spec().decode(Some(&png_obs)).unwrap();
        assert_eq!(a.digest, b.digest);
        let mut other = good();
        other.state = Some(state_tensor(&[0.1, 0.2, 0.4]));
        assert_ne!(spec().decode(Some(&other)).unwrap().digest, a.digest);
    }

    #[test]
    fn jpeg_decodes() {
        let mut o = good();
        let pixels = image::RgbImage::from_raw(6, 4, vec![128; 72]).unwrap();
        o.images.insert(
            "wrist".into(),
            encoded(
                DynamicImage::ImageRgb8(pixels),
                ImageFormat::Jpeg,
                ImageEncoding::Jpeg,
            ),
        );
        let d = spec().decode(Some(&o)).unwrap();
        assert_eq!(d.images[1].data.len(), 72);
    }

    fn err(o: &Observation) -> String {
        spec().decode(Some(o)).unwrap_err().to_string()
    }

    #[test]
    fn camera_set_errors_name_the_cameras() {
        let mut o = good();
        o.images.remove("wrist");
        let e = err(&o);
        assert!(
            e.contains("no camera \"wrist\"") && e.contains("[\"table\", \"wrist\"]"),
            "{e}"
        );
        let mut o = good();
        o.images.insert("head".into(), raw(4, 6, 0));
        assert!(err(&o).contains("unknown camera \"head\""));
        assert!(spec()
            .decode(None)
            .unwrap_err()
            .to_string()
            .contains("observation is required"));
    }

    #[test]
    fn image_errors_name_camera_and_expected_value() {
        let mut o = good();
        o.images.insert("table".into(), raw(5, 6, 0));
        assert!(
            err(&o).contains("observation.images[\"table\"] is 5x6 (height x width); expected 4x6"),
            "{}",
            err(&o)
        );
        let mut o = good();
        let mut bad = raw(4, 6, 0);
        bad.data = vec![0; 4 * 6 * 4];
        o.images.insert("table".into(), bad);
        assert!(
            err(&o).contains("expected 72") && err(&o).contains("alpha"),
            "{}",
            err(&o)
        );
        let mut o = good();
        let mut bad = raw(4, 6, 0);
        bad.encoding = 0;
        o.images.insert("table".into(), bad);
        assert!(
            err(&o).contains("IMAGE_ENCODING_UNSPECIFIED; expected RAW_RGB8, PNG or JPEG"),
            "{}",
            err(&o)
        );
        let mut o = good();
        o.images.insert(
            "table".into(),
            Image {
                encoding: ImageEncoding::Png as i32,
                height: 4,
                width: 6,
                data: vec![1, 2, 3],
            },
        );
        assert!(err(&o).contains("is not a valid PNG"), "{}", err(&o));
        let mut o = good();
        let rgba = image::RgbaImage::from_raw(6, 4, vec![9; 96]).unwrap();
        o.images.insert(
            "table".into(),
            encoded(
                DynamicImage::ImageRgba8(rgba),
                ImageFormat::Png,
                ImageEncoding::Png,
            ),
        );
        assert!(
            err(&o).contains("4 channels") && err(&o).contains("expected 3 channels"),
            "{}",
            err(&o)
        );
        let mut o = good();
        let big = image::RgbImage::from_raw(12, 4, vec![9; 144]).unwrap();
        o.images.insert(
            "table".into(),
            encoded(
                DynamicImage::ImageRgb8(big),
                ImageFormat::Png,
                ImageEncoding::Png,
            ),
        );
        assert!(err(&o).contains("4x12"), "{}", err(&o));
    }

    #[test]
    fn state_errors() {
        let set = |t: Option<Tensor>| {
            let mut o = good();
            o.state = t;
            err(&o)
        };
        assert!(set(None).contains("observation.state is required"));
        let mut t = state_tensor(&[1.0, 2.0, 3.0]);
        t.dtype = DType::Int32 as i32;
        assert!(set(Some(t)).contains("dtype is INT32; expected FLOAT32"));
        assert!(set(Some(state_tensor(&[1.0, 2.0]))).contains("shape is [2]; expected [3]"));
        let mut t = state_tensor(&[1.0, 2.0, 3.0]);
        t.data.pop();
        assert!(set(Some(t)).contains("has 11 bytes; expected 12"));
        assert!(
            set(Some(state_tensor(&[1.0, f32::NAN, 3.0]))).contains("observation.state[1] is NaN")
        );
        assert!(set(Some(state_tensor(&[1.0, 2.0, f32::INFINITY])))
            .contains("observation.state[2] is inf"));
        let f64s = Tensor {
            dtype: DType::Float64 as i32,
            shape: vec![3],
            data: [1.0f64, 2.0, 1e300]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        };
        assert!(set(Some(f64s.clone())).contains("observation.state[2] is 1e300"));
        let mut ok = f64s;
        ok.data = [1.0f64, 2.0, 3.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mut o = good();
        o.state = Some(ok);
        assert_eq!(spec().decode(Some(&o)).unwrap().state, vec![1.0, 2.0, 3.0]);
    }

    #[test]
    fn ids_and_instructions() {
        assert!(validate_episode_id("ep-1").is_ok());
        assert!(validate_episode_id("")
            .unwrap_err()
            .to_string()
            .contains("expected 1 to 128 bytes"));
        assert!(validate_episode_id(&"x".repeat(129)).is_err());
        assert!(validate_episode_id("a\nb")
            .unwrap_err()
            .to_string()
            .contains("byte 1"));
        assert_eq!(validate_instruction("  pick  ").unwrap(), "pick");
        assert!(validate_instruction("   ")
            .unwrap_err()
            .to_string()
            .contains("instruction is empty"));
        assert!(validate_instruction(&"a".repeat(5000)).is_err());
    }
}
