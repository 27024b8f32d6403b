//! The H.264 decoder of the MP4 source: openh264 with error concealment on, so that a damaged
//! sample costs a concealed picture instead of every picture up to the next IDR (issue 13).
//!
//! The `openh264` crate (0.9) starts its decoder with concealment off and its `decode` refuses any
//! picture that comes with a non-zero decoding state, a concealed one included. This wrapper turns
//! concealment on and calls `DecodeFrame2` / `FlushFrame` itself through the crate's raw API (as
//! `DecodeFrameNoDelay` does, but keeping the picture of the first call), accepts a picture
//! whenever the decoder hands one out (`iBufferStatus == 1`) without a fatal state bit, and lends
//! its planes, checked against the dimensions and strides the decoder reports, to the caller for
//! the time of the call (no copy: the conversion to RGB reads them in place).
//!
//! This is the one module of the workspace allowed `unsafe` (the workspace lint denies it): four
//! calls through the C API's function table, one read of a C union and three slices over the
//! decoder's picture planes, each under a `// SAFETY:` comment. Everything else, the RGB conversion included
//! ([`super::i420_rgb`]), is safe code.

#![allow(unsafe_code)]

use std::os::raw::{c_int, c_void};
use std::ptr::{null, null_mut};

use openh264::OpenH264API;
use openh264::decoder::{Decoder, DecoderConfig, Flush};
use openh264_sys2::{
    DECODER_OPTION_ERROR_CON_IDC, DECODER_OPTION_NUM_OF_FRAMES_REMAINING_IN_BUFFER, DECODING_STATE,
    ERROR_CON_IDC, SBufferInfo, dsDataErrorConcealed, dsDstBufNeedExpan, dsErrorFree,
    dsFramePending, dsInitialOptExpected, dsInvalidArgument, dsOutOfMemory, dsRefListNullPtrs,
    videoFormatI420,
};

use super::i420_rgb::Planes;

/// Which error concealment openh264 applies to a damaged picture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Concealment {
    /// None: after an error openh264 drops every picture up to the next IDR (the crate's default).
    #[cfg_attr(not(test), allow(dead_code))]
    Off,
    /// Lost macroblocks copied from the co-located ones of the previous picture, across IDRs
    /// (`ERROR_CON_SLICE_COPY_CROSS_IDR`).
    SliceCopy,
    /// Lost macroblocks predicted with the motion vectors of their neighbours, across IDRs
    /// (`ERROR_CON_SLICE_MV_COPY_CROSS_IDR`).
    #[cfg_attr(not(test), allow(dead_code))]
    SliceMvCopy,
}

impl Concealment {
    fn idc(self) -> ERROR_CON_IDC {
        match self {
            Concealment::Off => openh264_sys2::ERROR_CON_DISABLE,
            Concealment::SliceCopy => openh264_sys2::ERROR_CON_SLICE_COPY_CROSS_IDR,
            Concealment::SliceMvCopy => openh264_sys2::ERROR_CON_SLICE_MV_COPY_CROSS_IDR,
        }
    }
}

/// State bits after which no picture of the call can be trusted: the decoder itself failed, as
/// opposed to the bitstream being damaged (`dsRefLost`, `dsBitstreamError`, ...), which concealment
/// covers.
const FATAL_STATE: DECODING_STATE = dsOutOfMemory
    | dsInvalidArgument
    | dsInitialOptExpected
    | dsDstBufNeedExpan
    | dsRefListNullPtrs;

/// A decoding state openh264 reported for a sample or a flush (its bits, see [`state_words`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct DecodeFailure(pub DECODING_STATE);

impl std::fmt::Display for DecodeFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&state_words(i64::from(self.0)))
    }
}

/// A readable account of an openh264 decoding state: its bits in words.
pub(crate) fn state_words(code: i64) -> String {
    let names = [
        (0x02, "reference picture lost"),
        (0x04, "bitstream error"),
        (0x08, "dependent layer lost"),
        (0x10, "no parameter sets"),
        (0x20, "data error concealed"),
        (0x40, "reference list empty"),
        (0x1000, "invalid argument"),
        (0x2000, "initialisation expected"),
        (0x4000, "out of memory"),
        (0x8000, "output buffer too small"),
    ];
    let words: Vec<&str> = names
        .iter()
        .filter(|(bit, _)| code & bit != 0)
        .map(|(_, w)| *w)
        .collect();
    if words.is_empty() {
        format!("openh264 status {code}")
    } else {
        format!("{}, openh264 status {code}", words.join(", "))
    }
}

/// What one call to the decoder gave.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Decoded {
    /// Pictures that came out (0 to 2), each handed to the caller's `on_picture`.
    pub pictures: usize,
    /// The decoder reported damage it concealed: a picture of this call (or, when pictures are
    /// reordered, one that comes out later) has concealed macroblocks.
    pub concealed: bool,
}

/// openh264 with error concealment, decoding Annex-B access units into I420 [`Planes`].
pub(crate) struct H264Decoder {
    decoder: Decoder,
}

impl H264Decoder {
    /// Starts a decoder (bundled openh264, no reordering delay added by the crate).
    ///
    /// # Errors
    /// openh264's message when it cannot start, or the state it returned for the option.
    pub(crate) fn new(concealment: Concealment) -> Result<Self, String> {
        let config = DecoderConfig::new().flush_after_decode(Flush::NoFlush);
        let mut decoder = Decoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| state_words(e.native_code()))?;
        let mut idc: ERROR_CON_IDC = concealment.idc();
        // SAFETY: `raw_api` is unsafe because options the crate relies on must not be changed; it
        // only reads the concealment option when it starts the decoder (done above). `SetOption`
        // with DECODER_OPTION_ERROR_CON_IDC reads one `int` through the pointer, which points to
        // `idc`, alive for the call.
        let status = unsafe {
            decoder.raw_api().set_option(
                DECODER_OPTION_ERROR_CON_IDC,
                std::ptr::from_mut(&mut idc).cast::<c_void>(),
            )
        };
        if status != 0 {
            return Err(format!(
                "cannot turn on error concealment (openh264 status {status})"
            ));
        }
        Ok(Self { decoder })
    }

    /// Decodes one access unit (Annex-B, parameter sets in front when needed), handing each
    /// picture that comes out to `on_picture` while the decoder's memory holds it (the planes are
    /// borrowed for that call only, so they are neither copied nor kept).
    ///
    /// This is openh264's `DecodeFrameNoDelay` (the data, then an empty call that ends the access
    /// unit), except that a picture the first call gives is kept: `DecodeFrameNoDelay` clears it
    /// in the second call, and with concealment on that picture is the concealed one.
    ///
    /// # Errors
    /// The decoding state when the decoder refused the sample: a fatal state, or damage that gave
    /// neither a picture nor concealment. A picture with a damaged state is accepted (it is what
    /// concealment gives).
    pub(crate) fn decode(
        &mut self,
        access_unit: &[u8],
        on_picture: &mut dyn FnMut(&Planes<'_>),
    ) -> Result<Decoded, DecodeFailure> {
        let len =
            c_int::try_from(access_unit.len()).map_err(|_| DecodeFailure(dsInvalidArgument))?;
        let mut got = Decoded::default();
        let mut state = dsErrorFree;
        for (src, len) in [(access_unit.as_ptr(), len), (null(), 0)] {
            let mut dst: [*mut u8; 3] = [null_mut(); 3];
            let mut info = SBufferInfo::default();
            // SAFETY: `DecodeFrame2` reads `len` bytes from `src` (the access unit's own pointer
            // and length, or null and 0, which ends the access unit), writes three plane pointers
            // into `dst` (an array of three) and fills `info`; both are locals alive for the call.
            // The decoder object is owned by `self.decoder` and used from this thread only
            // (`&mut self`); `raw_api` changes no option here.
            let call = unsafe {
                self.decoder
                    .raw_api()
                    .decode_frame2(src, len, dst.as_mut_ptr(), &raw mut info)
            };
            state |= call;
            if call & FATAL_STATE != 0 {
                return Err(DecodeFailure(state));
            }
            if info.iBufferStatus == 1 {
                with_planes(&dst, &info, on_picture)
                    .ok_or(DecodeFailure(state | dsInvalidArgument))?;
                got.pictures += 1;
            }
        }
        Self::judge(state, got)
    }

    /// Hands the next picture the decoder still holds (reordering), if any, to `on_picture`.
    ///
    /// # Errors
    /// As [`H264Decoder::decode`].
    pub(crate) fn flush(
        &mut self,
        on_picture: &mut dyn FnMut(&Planes<'_>),
    ) -> Result<Decoded, DecodeFailure> {
        let mut remaining: c_int = 0;
        // SAFETY: `GetOption` with DECODER_OPTION_NUM_OF_FRAMES_REMAINING_IN_BUFFER writes one
        // `int` through the pointer, which points to `remaining`, alive for the call.
        let status = unsafe {
            self.decoder.raw_api().get_option(
                DECODER_OPTION_NUM_OF_FRAMES_REMAINING_IN_BUFFER,
                std::ptr::from_mut(&mut remaining).cast::<c_void>(),
            )
        };
        if status != 0 || remaining <= 0 {
            return Ok(Decoded::default());
        }
        let mut dst: [*mut u8; 3] = [null_mut(); 3];
        let mut info = SBufferInfo::default();
        // SAFETY: `FlushFrame` writes three plane pointers into `dst` (an array of three) and fills
        // `info`, both locals alive for the call; the decoder is used from this thread only.
        let state = unsafe {
            self.decoder
                .raw_api()
                .flush_frame(dst.as_mut_ptr(), &raw mut info)
        };
        if state & FATAL_STATE != 0 {
            return Err(DecodeFailure(state));
        }
        let mut got = Decoded::default();
        if info.iBufferStatus == 1 {
            with_planes(&dst, &info, on_picture).ok_or(DecodeFailure(state | dsInvalidArgument))?;
            got.pictures = 1;
        }
        Self::judge(state, got)
    }

    /// The acceptance rule: pictures are kept whatever the damage (concealment made them); damage
    /// without a picture is a refusal unless the decoder says it concealed it (the picture is held
    /// for reordering).
    fn judge(state: DECODING_STATE, mut got: Decoded) -> Result<Decoded, DecodeFailure> {
        let damage = state & !dsFramePending;
        got.concealed = damage != 0;
        if damage != 0 && got.pictures == 0 && damage & dsDataErrorConcealed == 0 {
            return Err(DecodeFailure(state));
        }
        Ok(got)
    }
}

/// Hands the picture the decoder just gave out to `f`; `None` when its description is not a sane
/// I420 picture (then nothing is read).
fn with_planes(
    dst: &[*mut u8; 3],
    info: &SBufferInfo,
    f: &mut dyn FnMut(&Planes<'_>),
) -> Option<()> {
    // SAFETY: `UsrData` is a union with the one member `sSystemBuffer`, which openh264 fills for
    // every decoded picture (and `SBufferInfo::default()` zeroes); reading it reads initialised
    // plain integers.
    let sys = unsafe { info.UsrData.sSystemBuffer };
    let layout = PlaneLayout::new(
        sys.iWidth,
        sys.iHeight,
        sys.iStride[0],
        sys.iStride[1],
        sys.iFormat,
    )?;
    if dst.iter().any(|p| p.is_null()) {
        return None;
    }
    // SAFETY: openh264 handed out this picture (`iBufferStatus == 1`) with these pointers and this
    // layout: each plane holds at least `rows` rows of `stride` bytes (its buffers are padded
    // beyond that). `PlaneLayout::new` checked the figures are positive, the strides at least the
    // row widths and at most twice the largest side, so no size overflows; the lengths used here
    // end at the last row's last pixel, within `rows * stride`. openh264 does not touch the
    // picture until its next call, and the slices live only inside this function, which makes no
    // decoder call: `f` gets them for its own call and cannot keep them (the lifetime is local).
    let (y, u, v) = unsafe {
        (
            std::slice::from_raw_parts(dst[0].cast_const(), layout.y_len),
            std::slice::from_raw_parts(dst[1].cast_const(), layout.uv_len),
            std::slice::from_raw_parts(dst[2].cast_const(), layout.uv_len),
        )
    };
    let planes = Planes::new(
        layout.width,
        layout.height,
        (y, layout.y_stride),
        (u, layout.uv_stride),
        v,
    )?;
    f(&planes);
    Some(())
}

/// The checked layout of a picture openh264 describes in an `SBufferInfo`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PlaneLayout {
    width: usize,
    height: usize,
    y_stride: usize,
    uv_stride: usize,
    /// Bytes from the start of the luma plane to the end of its last row's pixels.
    y_len: usize,
    /// The same for each chroma plane.
    uv_len: usize,
}

impl PlaneLayout {
    /// `None` unless the picture is I420 with sides in `1..=MAX_FRAME_SIDE_PX` and strides from
    /// the row width to twice `MAX_FRAME_SIDE_PX` (so no size overflows).
    fn new(
        width: c_int,
        height: c_int,
        y_stride: c_int,
        uv_stride: c_int,
        format: c_int,
    ) -> Option<Self> {
        if format != videoFormatI420 as c_int {
            return None;
        }
        let max = roadwatch::frame::MAX_FRAME_SIDE_PX as usize;
        let side = |v: c_int| usize::try_from(v).ok().filter(|&v| (1..=max).contains(&v));
        let (width, height) = (side(width)?, side(height)?);
        // openh264 pads each row by 32 bytes a side; twice the largest side bounds any stride.
        let stride = |v: c_int, row: usize| {
            usize::try_from(v)
                .ok()
                .filter(|&s| s >= row && s <= 2 * max)
        };
        let (cw, ch) = (width.div_ceil(2), height.div_ceil(2));
        let (y_stride, uv_stride) = (stride(y_stride, width)?, stride(uv_stride, cw)?);
        let y_len = y_stride.checked_mul(height - 1)?.checked_add(width)?;
        let uv_len = uv_stride.checked_mul(ch - 1)?.checked_add(cw)?;
        Some(Self {
            width,
            height,
            y_stride,
            uv_stride,
            y_len,
            uv_len,
        })
    }
}

#[cfg(test)]
mod tests;
