//! H.264 (openh264) in MP4 (the mp4 crate): no ffmpeg needed.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use openh264::encoder::{
    BitRate, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, QpRange,
    RateControlMode,
};
use openh264::formats::{RgbaSliceU8, YUVBuffer};
use openh264::OpenH264API;

use crate::{Frame, RenderError};

/// Strips an Annex B start code.
fn payload(nal: &[u8]) -> &[u8] {
    if nal.starts_with(&[0, 0, 0, 1]) {
        &nal[4..]
    } else if nal.starts_with(&[0, 0, 1]) {
        &nal[3..]
    } else {
        nal
    }
}

/// Writes frames to an MP4 file: `path.part` until [`VideoWriter::finish`].
pub struct VideoWriter {
    encoder: Encoder,
    mp4: Option<mp4::Mp4Writer<BufWriter<File>>>,
    file: Option<BufWriter<File>>,
    path: PathBuf,
    /// Renames the `.part` on finish, removes it otherwise.
    guard: Option<output::PartGuard>,
    fps: u32,
    width: u32,
    height: u32,
    frames: u64,
    yuv: YUVBuffer,
}

impl VideoWriter {
    /// Constant quality: rate control off, QP 18–24, no frame skipping (openh264's default of
    /// 120 kbit/s with skipping leaves ghost trails on moving parts, and its bitrate modes
    /// cannot hold a rate without skipping frames); an IDR frame every 2 s.
    pub fn create(path: &Path, width: u32, height: u32, fps: u32) -> Result<Self, RenderError> {
        let err = |problem: String| RenderError::Video {
            path: path.to_path_buf(),
            problem,
        };
        if !width.is_multiple_of(2) || !height.is_multiple_of(2) || fps == 0 {
            return Err(err(format!("{width}x{height} at {fps} fps: fix: H.264 needs an even width and height and fps ≥ 1")));
        }
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(20_000_000))
            .max_frame_rate(FrameRate::from_hz(fps as f32))
            .rate_control_mode(RateControlMode::Off)
            .qp(QpRange::new(18, 24))
            .skip_frames(false)
            .intra_frame_period(IntraFramePeriod::from_num_frames(2 * fps));
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| err(format!("encoder: {e}")))?;
        // registered with the output crate (an interrupt removes it); a FIFO or a device
        // under the video's name or its .part is refused, never replaced
        let (file, guard) = output::PartFile::create(path)
            .and_then(|f| f.into_file())
            .map_err(|e| {
                err(format!(
                    "{e}; fix: choose a regular file in a folder you can write to"
                ))
            })?;
        Ok(Self {
            encoder,
            mp4: None,
            file: Some(BufWriter::new(file)),
            path: path.to_path_buf(),
            guard: Some(guard),
            fps,
            width,
            height,
            frames: 0,
            yuv: YUVBuffer::new(width as usize, height as usize),
        })
    }

    fn err(&self, problem: String) -> RenderError {
        RenderError::Video {
            path: self.path.clone(),
            problem,
        }
    }

    /// Encodes one frame (every frame becomes one sample: none is skipped).
    pub fn push(&mut self, frame: &Frame) -> Result<(), RenderError> {
        if frame.width() != self.width || frame.height() != self.height {
            return Err(self.err(format!(
                "frame {}x{} in a {}x{} video",
                frame.width(),
                frame.height(),
                self.width,
                self.height
            )));
        }
        self.yuv.read_rgba8(RgbaSliceU8::new(
            frame.as_raw(),
            (self.width as usize, self.height as usize),
        ));
        let bs = self
            .encoder
            .encode(&self.yuv)
            .map_err(|e| RenderError::Video {
                path: self.path.clone(),
                problem: format!("encode: {e}"),
            })?;
        let mut sps = None;
        let mut pps = None;
        let mut sample = Vec::new();
        for l in 0..bs.num_layers() {
            let layer = bs.layer(l).expect("index below num_layers");
            for n in 0..layer.nal_count() {
                let nal = payload(layer.nal_unit(n).expect("index below nal_count"));
                match nal.first().map(|b| b & 0x1f) {
                    Some(7) => sps = Some(nal.to_vec()),
                    Some(8) => pps = Some(nal.to_vec()),
                    Some(_) => {
                        sample.extend_from_slice(&(nal.len() as u32).to_be_bytes());
                        sample.extend_from_slice(nal);
                    }
                    None => {}
                }
            }
        }
        let sync = matches!(bs.frame_type(), FrameType::IDR | FrameType::I);
        if sample.is_empty() {
            return Err(self.err(format!("the encoder dropped frame {}", self.frames)));
        }
        if self.mp4.is_none() {
            let (Some(sps), Some(pps)) = (sps, pps) else {
                return Err(self.err("the first frame carries no SPS/PPS".into()));
            };
            let file = self.file.take().expect("file until the track is added");
            let brand = |s: &str| s.parse::<mp4::FourCC>().expect("four letters");
            let mut w = mp4::Mp4Writer::write_start(
                file,
                &mp4::Mp4Config {
                    major_brand: brand("isom"),
                    minor_version: 512,
                    compatible_brands: vec![
                        brand("isom"),
                        brand("iso2"),
                        brand("avc1"),
                        brand("mp41"),
                    ],
                    // the movie's timescale is the frame rate: the mp4 crate adds each
                    // sample's duration to the track header converted to the movie's timescale
                    // in integers, which at 1000 against 30 fps loses 1/3 ms a frame (a 50 s
                    // video said 49.5 s)
                    timescale: self.fps,
                },
            )
            .map_err(|e| RenderError::Video {
                path: self.path.clone(),
                problem: e.to_string(),
            })?;
            w.add_track(&mp4::TrackConfig {
                track_type: mp4::TrackType::Video,
                timescale: self.fps,
                language: "und".into(),
                media_conf: mp4::MediaConfig::AvcConfig(mp4::AvcConfig {
                    width: self.width as u16,
                    height: self.height as u16,
                    seq_param_set: sps,
                    pic_param_set: pps,
                }),
            })
            .map_err(|e| RenderError::Video {
                path: self.path.clone(),
                problem: e.to_string(),
            })?;
            self.mp4 = Some(w);
        }
        let s = mp4::Mp4Sample {
            start_time: self.frames,
            duration: 1,
            rendering_offset: 0,
            is_sync: sync,
            bytes: bytes::Bytes::from(sample),
        };
        let r = self.mp4.as_mut().expect("set above").write_sample(1, &s);
        r.map_err(|e| self.err(e.to_string()))?;
        self.frames += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Writes the index and gives the file its final name.
    pub fn finish(mut self) -> Result<PathBuf, RenderError> {
        let mut w = self
            .mp4
            .take()
            .ok_or_else(|| self.err("no frame was written".into()))?;
        w.write_end().map_err(|e| self.err(e.to_string()))?;
        let mut file = w.into_writer();
        std::io::Write::flush(&mut file).map_err(|e| self.err(e.to_string()))?;
        drop(file);
        let guard = self.guard.take().expect("finish once");
        guard.commit().map_err(|e| self.err(e.to_string()))
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        // close the file before its guard removes it
        self.mp4.take();
        self.file.take();
        self.guard.take();
    }
}

/// What decoding a video gives back.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    /// Track duration, s.
    pub duration_s: f64,
    /// The first decoded frame, RGB.
    pub first: Option<image::RgbImage>,
}

/// Decodes every sample of the video track with openh264.
pub fn decode(path: &Path) -> Result<Decoded, RenderError> {
    let err = |problem: String| RenderError::Video {
        path: path.to_path_buf(),
        problem,
    };
    let f = File::open(path).map_err(|e| err(e.to_string()))?;
    let size = f.metadata().map_err(|e| err(e.to_string()))?.len();
    let mut r =
        mp4::Mp4Reader::read_header(BufReader::new(f), size).map_err(|e| err(e.to_string()))?;
    let (id, track) = r
        .tracks()
        .iter()
        .find(|(_, t)| matches!(t.track_type(), Ok(mp4::TrackType::Video)))
        .map(|(id, t)| (*id, t))
        .ok_or_else(|| err("no video track".into()))?;
    let (w, h) = (track.width() as u32, track.height() as u32);
    let duration_s = track.duration().as_secs_f64();
    let mut head = Vec::new();
    for ps in [
        track.sequence_parameter_set(),
        track.picture_parameter_set(),
    ] {
        head.extend_from_slice(&[0, 0, 0, 1]);
        head.extend_from_slice(ps.map_err(|e| err(e.to_string()))?);
    }
    let count = track.sample_count();
    let mut dec = openh264::decoder::Decoder::new().map_err(|e| err(e.to_string()))?;
    let mut frames = 0;
    let mut first = None;
    for s in 1..=count {
        let sample = r
            .read_sample(id, s)
            .map_err(|e| err(e.to_string()))?
            .ok_or_else(|| err(format!("sample {s} missing")))?;
        let mut annexb = if s == 1 { head.clone() } else { Vec::new() };
        let mut b = &sample.bytes[..];
        while b.len() >= 4 {
            let n = u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize;
            annexb.extend_from_slice(&[0, 0, 0, 1]);
            annexb.extend_from_slice(&b[4..4 + n.min(b.len() - 4)]);
            b = &b[(4 + n).min(b.len())..];
        }
        if let Some(yuv) = dec
            .decode(&annexb)
            .map_err(|e| err(format!("sample {s}: {e}")))?
        {
            if first.is_none() {
                let mut rgb = vec![0u8; (w * h * 3) as usize];
                yuv.write_rgb8(&mut rgb);
                first = image::RgbImage::from_raw(w, h, rgb);
            }
            frames += 1;
        }
    }
    frames += dec.flush_remaining().map_err(|e| err(e.to_string()))?.len() as u32;
    Ok(Decoded {
        frames,
        width: w,
        height: h,
        duration_s,
        first,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn movie_track_and_media_headers_give_frames_over_fps_exactly() {
        for (frames, fps) in [(45u32, 30u32), (7, 24), (61, 60)] {
            let path = std::env::temp_dir().join(format!(
                "cuetwin-video-{}-{frames}-{fps}.mp4",
                std::process::id()
            ));
            let mut w = VideoWriter::create(&path, 64, 48, fps).unwrap();
            for k in 0..frames {
                let shade = (k * 255 / frames) as u8;
                w.push(&image::RgbaImage::from_pixel(
                    64,
                    48,
                    image::Rgba([shade, 40, 200, 255]),
                ))
                .unwrap();
            }
            w.finish().unwrap();
            let size = std::fs::metadata(&path).unwrap().len();
            let r = mp4::Mp4Reader::read_header(BufReader::new(File::open(&path).unwrap()), size)
                .unwrap();
            let want = frames as f64 / fps as f64;
            let mvhd = &r.moov.mvhd;
            let movie_s = mvhd.duration as f64 / mvhd.timescale as f64;
            let trak = &r.moov.traks[0];
            let track_s = trak.tkhd.duration as f64 / mvhd.timescale as f64;
            let mdhd = &trak.mdia.mdhd;
            let media_s = mdhd.duration as f64 / mdhd.timescale as f64;
            for (what, got) in [("mvhd", movie_s), ("tkhd", track_s), ("mdhd", media_s)] {
                assert!(
                    (got - want).abs() < 1e-9,
                    "{what}: {got} s for {frames} frames at {fps} fps"
                );
            }
            assert_eq!(decode(&path).unwrap().frames, frames);
            let _ = std::fs::remove_file(&path);
        }
    }
}
