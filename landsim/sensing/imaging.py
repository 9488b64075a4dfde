"""Image formation of a real camera, applied to the ideal pinhole render.

The renderer (:mod:`landsim.sensing.render`) draws an ideal image: exact
pinhole geometry, 8-bit sRGB of albedo x irradiance, no noise. An
:class:`ImageChain` turns it into what a camera delivers, in this order:

1. **optics**, in the scene's linear light (the render's sRGB decoded):

   a. *haze* (Koschmieder): ``L' = L t + A (1 - t)``, ``t = exp(-3.912 d / V)``
      with ``d`` the range along each pixel's ray from the depth buffer
      (pixels without geometry, the sky, are infinitely far: pure airlight);
   b. *lighting field*: a low-frequency multiplicative irradiance field of
      cloud shadows and a gradient (ground only; sun direction and the
      scene's shading stay in :class:`~landsim.sensing.render.RenderConfig`);
   c. *defocus*: Gaussian point-spread function;
   d. *motion blur, rolling shutter and lens distortion* in one resampling:
      each sensor pixel ``p`` sees the undistorted pinhole point ``q(p)``
      (Brown-Conrady inverse), which during the exposure moves with the
      image-plane flow ``F(q)`` of the camera's rotation and translation
      (from the depth buffer). The pixel is the mean of N bilinear samples
      of the render at ``q - F(q) t_j`` over the times ``t_j`` of its row's
      exposure (midpoint rule; with a rolling shutter the row's exposure is
      shifted by its readout time). N = ceil(longest streak in px) + 1,
      capped by ``motion_blur_max_samples``, so samples are < 1 px apart and
      bilinear interpolation fills the gaps (none below 0.5 px: that box
      widens a 0.6 px defocus by < 3 %); each sample is one ``cv2.remap``
      of the whole Bayer mosaic, each site sampling only the colour plane
      its filter passes: the planes are stacked in one array with margins
      of copies of their edge rows (so that each keeps its own
      BORDER_REPLICATE), and each site's map is shifted to the rows of its
      plane. Sub-frame accumulation (re-rendering) would cost a render
      per sample; the remap samples are exact to first order in the
      exposure (the flow is taken constant along one streak: a 20 px arc
      at the corner of a roll differs from its chord by < 0.1 px).
      The maps ``q - F t_row`` and ``F`` are computed exactly (distortion
      inverted by Newton's method, 1/Z of the render at q) on a grid of
      nodes and upsampled bilinearly; the spacing is halved from 32 px
      until the interpolation error bound is below 0.004 px. Exact for a
      smooth depth (on the ground plane 1/Z is affine in the image); a
      depth discontinuity would be smeared over one grid cell.

2. **sensor**, in electrons (``sensor_model``): signal ``= linear x white
   photon rate x QE x exposure x PRNU``, plus dark current ``x exposure``;
   shot noise and read noise as one Gaussian of variance ``mean + read^2``
   (Poisson's variance; its skew below ~20 e- is not modelled), plus the
   fixed DSNU offset; clip at full well; ADC: ``DN = round(black + e /
   (e- per DN))`` clipped to ``adc_bits``. Colour: an RGGB Bayer mosaic
   (each pixel samples one colour plane), a monochrome sensor (BT.601
   luminance), or three full planes (``"rgb"``, as a 3-chip camera).

3. **ISP**: black-level subtraction, digital gain, tone curve, 8 bit (one
   look-up table from DN), then demosaicing (OpenCV's edge-aware bilinear,
   on the 8-bit mosaic: demosaicing the 12-bit linear mosaic instead would
   cost a 3-plane table look-up, ~4 ms a frame).

4. **compression**: JPEG through ``cv2.imencode``/``imdecode`` (see
   :class:`ImagingConfig` for what ``"h264-like"`` is and is not).

Timing: the render is the camera's pose at the middle of the exposure of the
sensor's centre row; row ``r`` is exposed ``(r - (H - 1) / 2) x
rolling_shutter_line_s`` later (:meth:`ImageChain.row_time_offset_s`).

Auto-exposure lags by one frame, as a camera's does: the exposure and gain
of a frame are chosen from the previous frame's metered mean (the raw
signal above black, times the gain), ``exposure x gain <- exposure x gain x
target / measured``, exposure first (up to ``max_exposure_s``), then gain.
The first frame after construction or :meth:`ImageChain.restart` meters
its own noise-free optical image. The exposure is an output
(:attr:`ImagedFrame.exposure_s`) and sets the motion blur.

Random numbers: the fixed patterns (PRNU, DSNU) and the lighting field are
drawn once, when the chain is made, from child streams of its generator
(switching one source does not change another's pattern). Per frame, the
frame's generator draws one integer per Bayer lattice (4), per colour plane
(3, ``"rgb"``) or one (mono); they seed OpenCV's generator (of the thread
that draws) for each noise block, a band of rows of a raw plane (four bands
of the mosaic, or of the mono plane, two of each ``"rgb"`` plane; through a
numpy ``SeedSequence`` of the integers where the counts differ), which draws
that block's normal deviates in float32 (``cv2.randn`` is ~4x faster than
numpy's at 1.25 Mpx): the same generator state gives the same image.

Threads: the colour planes, two halves of rows of the sampling and the
sensor, and two strips of the ISP and the JPEG are processed on ``threads``
worker threads (OpenCV releases the GIL); the image is the same, bit for
bit, with any number (a strip is demosaiced from the rows the demosaicing
reaches beyond it).

Precision: ``cv2.remap`` rounds sampling positions to 1/32 px (so a sample
is placed within 0.016 px); the sampling maps are interpolated to 0.004 px.
The lighting field is fixed in the image (a real cloud shadow moves with
the ground). ``benchmarks/bench_imaging.py`` measures the cost.
"""

from __future__ import annotations

import functools
import itertools
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from landsim.validate import finite_array, generator, non_negative, positive, vector

__all__ = [
    "IMAGING_IDEAL",
    "IMAGING_PAPER_BENCH",
    "IMAGING_REALISTIC",
    "IMAGING_KEYS",
    "imaging_config",
    "ImageChain",
    "ImagedFrame",
    "ImagingConfig",
    "distort_points",
    "photons_per_lux_s_m2",
    "undistort_points",
]

#: Koschmieder's constant: -ln(0.02), the 2 % contrast threshold that defines
#: the meteorological visibility V.
KOSCHMIEDER = 3.912

#: Photons (400-700 nm) per second per square metre per lux of daylight:
#: 1 umol m^-2 s^-1 of sunlight is 54 lux (Thimijan & Heins 1983,
#: "Photometric, radiometric and quantum light units of measure",
#: HortScience 18:818), i.e. 6.022e17 / 54 photons.
photons_per_lux_s_m2 = 6.022e17 / 54.0

_COLOUR_FILTERS = ("bayer", "mono", "rgb")
_TONE_CURVES = ("srgb", "gamma2.2", "linear")
_COMPRESSIONS = ("none", "jpeg", "h264-like")
#: cv2.remap places samples on a 1/32 px grid; interpolating the sampling
#: maps (distortion, flow) to well below that is enough.
_MAP_TOLERANCE_PX = 0.004
#: A streak shorter than this is not drawn: its box std (< 0.15 px) widens a
#: 0.6 px defocus PSF by < 3 %.
_NEGLIGIBLE_STREAK_PX = 0.5
#: A rolling-shutter shift smaller than this is not resampled.
_NEGLIGIBLE_SHIFT_PX = 0.01
#: BT.601 luminance weights (what cv2's RGB2GRAY uses), for the mono sensor.
_LUMA_RGB = (0.299, 0.587, 0.114)


# ------------------------------------------------------------------ config


@dataclass(frozen=True)
class ImagingConfig:
    """Every source of the image formation chain, each with one switch.

    Switches (the default config, :data:`IMAGING_IDEAL`, has all off and is
    the identity, bit for bit):

    ========================  ===========================================
    source                    off when
    ========================  ===========================================
    haze                      ``haze_visibility_km`` is inf (or 0)
    lighting field            ``lighting_field`` is False
    defocus                   ``defocus_sigma_px`` is 0
    motion blur               ``motion_blur`` is False
    rolling shutter           ``rolling_shutter_line_s`` is 0
    lens distortion           ``distortion`` is False (or ``dist`` None)
    sensor (noise, ADC, ISP)  ``sensor_model`` is False
    auto-exposure             ``auto_exposure`` is False
    compression               ``compression`` is ``"none"``
    ========================  ===========================================

    Parameters of the sources that a boolean switches keep the values of a
    small-UAV camera (:data:`IMAGING_REALISTIC`) as defaults; sources that a
    value switches default to off, and :data:`IMAGING_REALISTIC` holds
    their values. "chosen" marks a figure without a published source.

    Haze:

    * ``haze_visibility_km`` [km]: meteorological visibility V; inf = off.
      ``airlight_rgb``: 8-bit sRGB colour of the airlight (the horizon sky
      seen through the haze), chosen: a pale blue-grey.

    Lighting field (fixed in the image, drawn once per camera):

    * ``illumination_gradient`` [fraction]: irradiance change across the
      image width along a random direction (0.1: +-5 %, chosen);
    * ``cloud_shadow_cover`` [fraction of the image] in cloud shadow (0.3,
      chosen), ``cloud_scale_px`` [px]: correlation length of the shadow
      field (300, chosen: a few shadows per frame);
    * ``diffuse_fraction`` [fraction]: the ambient level, the share of the
      irradiance that is skylight and remains in shadow. 0.3: the render's
      defaults (ambient 0.3 of 0.96); clear-sky measurements give 0.1-0.2
      at high sun, overcast 1.

    Defocus: ``defocus_sigma_px`` [px], Gaussian PSF std; 0 = off. A
    Gaussian's MTF50 is 0.187 / sigma cycles/px: 0.6 px gives 0.31
    cycles/px, typical of ISO 12233 slanted-edge results of small-sensor
    zoom cameras (0.25-0.35 cycles/px; chosen within that range).

    Motion: ``motion_blur`` switches the exposure streak;
    ``motion_blur_max_samples`` caps the remap samples per pixel (16:
    streaks longer than ~15 px are drawn as samples > 1 px apart);
    ``rolling_shutter_line_s`` [s] between the exposure starts of
    successive rows, 0 = global shutter.

    Distortion: ``distortion`` switches the Brown-Conrady remap; the
    coefficients (k1, k2, p1, p2, k3; OpenCV's model) are passed per frame
    to :meth:`ImageChain.apply` (they depend on the zoom).

    Radiometry (what a white render pixel, linear value 1, collects):

    * ``scene_white_lux`` [lx]: illuminance that makes a white (albedo 1)
      Lambertian surface render as 255, i.e. the render's irradiance
      factor 1 (its defaults light level ground with 0.96 of it). 1e5 lx:
      clear-sky sun near 55 deg elevation gives ~8e4 lx direct plus ~1.5e4
      diffuse on level ground (sunlit ground spans 1e4-1e5 lx);
    * ``f_number`` (2.8, chosen: a zoom block camera near its wide end),
      ``lens_transmission`` (0.9, chosen: multi-coated zoom),
      ``pixel_pitch_um`` [um] (3.75: the paper's sensor).

      Image-plane illuminance of a distant Lambertian scene: ``E_s = E
      tau / (4 N^2)`` (cos^4 fall-off ignored); photons per pixel per
      second: ``E_s x photons_per_lux_s_m2 x pitch^2``, a third of them
      per colour plane behind a colour filter (all of them on a mono
      sensor). Defaults: 1e5 x 0.9 / 31.4 x 1.115e16 x 1.41e-11 / 3 =
      1.5e8 photons/s (:attr:`white_photon_rate_per_s`).

    Sensor (electrons; a Sony IMX-class 1/3 inch CMOS with 3.75 um pixels
    such as the IMX224; the ranges are those typical of EMVA 1288
    datasheets of machine-vision cameras with Sony CMOS sensors of 3.45-5.86
    um pixels, not the values of one datasheet -- the values within them
    are chosen):

    * ``colour_filter``: ``"bayer"`` (RGGB), ``"mono"`` or ``"rgb"``;
    * ``quantum_efficiency`` 0.65 (EMVA 1288 QE of Sony CMOS: 0.6-0.75 peak);
    * ``full_well_e`` [e-] 10 000 (saturation capacity ~6-12 ke- at 3.45-3.75 um);
    * ``read_noise_e`` [e-] 2.5 (temporal dark noise of Sony CMOS: 2-3 e-);
    * ``dark_current_e_per_s`` [e-/s] 10 (chosen: EMVA datasheets give ~1-10
      at 25-30 C, doubling every ~7 C; a gimbal camera runs warm;
      negligible below 10 ms anyway);
    * ``prnu_std`` [fraction] 0.01 (EMVA PRNU1288: 0.5-1.5 %);
    * ``dsnu_std_e`` [e-] 1.0 (EMVA DSNU1288 of CMOS: 0.5-2 e-);
    * ``adc_bits`` 12 (Sony IMX raw output: 10 or 12 bit);
    * ``black_level_fraction`` of the ADC range (1/16: 256 DN at 12 bit,
      chosen; a pedestal keeps negative read noise in the raw data).

    Exposure: with ``auto_exposure`` off, ``exposure_s`` [s] and ``gain``
    (digital, in the ISP) are fixed. Otherwise: ``ae_target_level``
    [fraction of full scale]: metered mean of the raw signal x gain (0.08,
    chosen: the default approach view renders at a mean linear level of
    0.11 and its white markers at 0.96, 8.6 times brighter, so metering for
    mid-grey (0.18) would clip them; 0.08 keeps them at ~0.7 of full scale,
    an exposure compensation of about -1.2 EV); ``min_exposure_s`` /
    ``max_exposure_s`` [s] (1e-5, chosen: one line time; 0.01, chosen: the exposure
    programme caps at 1/100 s against blur before raising gain);
    ``min_gain`` / ``max_gain`` (1 and 16 = 24 dB, chosen; Sony IMX analog
    gain reaches 30 dB+).

    ISP: ``tone_curve`` ``"srgb"`` (the IEC 61966-2-1 curve), ``"gamma2.2"``
    (power 1/2.2) or ``"linear"``.

    Compression: ``compression`` ``"none"``, ``"jpeg"`` (baseline JPEG,
    4:2:2 chroma as in camera MJPEG streams) or ``"h264-like"``: NOT a
    video codec -- a JPEG with 4:2:0 chroma (H.264's format) at
    ``compression_quality``; it has the intra-frame block-DCT quantisation
    and chroma loss, but no motion prediction, inter-frame drift, deblocking
    filter or rate control. ``compression_quality`` 1-100 (90: a camera's
    "fine" JPEG; use ~50-70 for an h264-like datalink stream, chosen).
    """

    # --- optics: haze
    haze_visibility_km: float = math.inf
    airlight_rgb: tuple[int, int, int] = (200, 210, 225)
    # --- optics: lighting field
    lighting_field: bool = False
    illumination_gradient: float = 0.1
    cloud_shadow_cover: float = 0.3
    cloud_scale_px: float = 300.0
    diffuse_fraction: float = 0.3
    # --- optics: defocus
    defocus_sigma_px: float = 0.0
    # --- optics: motion
    motion_blur: bool = False
    motion_blur_max_samples: int = 16
    rolling_shutter_line_s: float = 0.0
    # --- optics: distortion
    distortion: bool = False
    # --- radiometry
    scene_white_lux: float = 100_000.0
    f_number: float = 2.8
    lens_transmission: float = 0.9
    pixel_pitch_um: float = 3.75
    # --- sensor
    sensor_model: bool = False
    colour_filter: str = "bayer"
    quantum_efficiency: float = 0.65
    full_well_e: float = 10_000.0
    read_noise_e: float = 2.5
    dark_current_e_per_s: float = 10.0
    prnu_std: float = 0.01
    dsnu_std_e: float = 1.0
    adc_bits: int = 12
    black_level_fraction: float = 1.0 / 16.0
    # --- exposure
    auto_exposure: bool = False
    exposure_s: float = 1e-3
    gain: float = 1.0
    ae_target_level: float = 0.08
    min_exposure_s: float = 1e-5
    max_exposure_s: float = 0.01
    min_gain: float = 1.0
    max_gain: float = 16.0
    # --- ISP
    tone_curve: str = "srgb"
    # --- compression
    compression: str = "none"
    compression_quality: int = 90

    def __post_init__(self) -> None:
        non_negative(self.haze_visibility_km, "ImagingConfig.haze_visibility_km")
        rgb = self.airlight_rgb
        if len(rgb) != 3 or not all(isinstance(c, (int, np.integer)) and 0 <= c <= 255 for c in rgb):
            raise ValueError(f"ImagingConfig.airlight_rgb must be three integers in 0..255, got {rgb!r}")
        for name in ("lighting_field", "motion_blur", "distortion", "sensor_model", "auto_exposure"):
            if type(getattr(self, name)) is not bool:
                raise ValueError(f"ImagingConfig.{name} must be True or False, got {getattr(self, name)!r}")
        non_negative(self.illumination_gradient, "ImagingConfig.illumination_gradient", allow_inf=False)
        if self.illumination_gradient > 1.0:
            raise ValueError("ImagingConfig.illumination_gradient must be at most 1 (irradiance stays positive)")
        for name in ("cloud_shadow_cover", "diffuse_fraction", "prnu_std"):
            value = non_negative(getattr(self, name), f"ImagingConfig.{name}", allow_inf=False)
            if value > 1.0:
                raise ValueError(f"ImagingConfig.{name} must be in [0, 1], got {value!r}")
        positive(self.cloud_scale_px, "ImagingConfig.cloud_scale_px")
        non_negative(self.defocus_sigma_px, "ImagingConfig.defocus_sigma_px", allow_inf=False)
        if self.defocus_sigma_px > 20.0:
            raise ValueError("ImagingConfig.defocus_sigma_px must be at most 20 px")
        if not isinstance(self.motion_blur_max_samples, int) or not 2 <= self.motion_blur_max_samples <= 256:
            raise ValueError(f"ImagingConfig.motion_blur_max_samples must be an integer in 2..256, got {self.motion_blur_max_samples!r}")
        non_negative(self.rolling_shutter_line_s, "ImagingConfig.rolling_shutter_line_s", allow_inf=False)
        for name in ("scene_white_lux", "f_number", "pixel_pitch_um", "full_well_e", "exposure_s", "gain",
                     "ae_target_level", "min_exposure_s", "max_exposure_s", "min_gain", "max_gain"):
            positive(getattr(self, name), f"ImagingConfig.{name}")
        for name in ("lens_transmission", "quantum_efficiency"):
            value = positive(getattr(self, name), f"ImagingConfig.{name}")
            if value > 1.0:
                raise ValueError(f"ImagingConfig.{name} must be in (0, 1], got {value!r}")
        if self.colour_filter not in _COLOUR_FILTERS:
            raise ValueError(f"ImagingConfig.colour_filter must be one of {_COLOUR_FILTERS}, got {self.colour_filter!r}")
        for name in ("read_noise_e", "dark_current_e_per_s", "dsnu_std_e"):
            non_negative(getattr(self, name), f"ImagingConfig.{name}", allow_inf=False)
        if not isinstance(self.adc_bits, int) or not 8 <= self.adc_bits <= 16:
            raise ValueError(f"ImagingConfig.adc_bits must be an integer in 8..16, got {self.adc_bits!r}")
        if not 0.0 <= self.black_level_fraction <= 0.25:
            raise ValueError("ImagingConfig.black_level_fraction must be in [0, 0.25]")
        if self.ae_target_level >= 1.0:
            raise ValueError("ImagingConfig.ae_target_level must be below 1 (full scale)")
        if self.min_exposure_s > self.max_exposure_s:
            raise ValueError("ImagingConfig.min_exposure_s must be <= max_exposure_s")
        if not 1.0 <= self.min_gain <= self.max_gain:
            raise ValueError("ImagingConfig gains must satisfy 1 <= min_gain <= max_gain")
        if self.tone_curve not in _TONE_CURVES:
            raise ValueError(f"ImagingConfig.tone_curve must be one of {_TONE_CURVES}, got {self.tone_curve!r}")
        if self.compression not in _COMPRESSIONS:
            raise ValueError(f"ImagingConfig.compression must be one of {_COMPRESSIONS}, got {self.compression!r}")
        if not isinstance(self.compression_quality, int) or not 1 <= self.compression_quality <= 100:
            raise ValueError(f"ImagingConfig.compression_quality must be an integer in 1..100, got {self.compression_quality!r}")

    # -- derived quantities ----------------------------------------------------

    @property
    def haze(self) -> bool:
        return 0.0 < self.haze_visibility_km < math.inf

    @property
    def rolling_shutter(self) -> bool:
        return self.rolling_shutter_line_s > 0.0

    @property
    def changes_image(self) -> bool:
        """Whether any source alters the pixels (auto-exposure alone does not)."""
        return (self.haze or self.lighting_field or self.defocus_sigma_px > 0.0 or self.motion_blur
                or self.rolling_shutter or self.distortion or self.sensor_model or self.compression != "none")

    @property
    def white_photon_rate_per_s(self) -> float:
        """Photons per second that one pixel (one colour plane behind a colour
        filter) collects from a white render pixel (linear value 1)."""
        sensor_lux = self.scene_white_lux * self.lens_transmission / (4.0 * self.f_number**2)
        band = 1.0 if self.colour_filter == "mono" else 1.0 / 3.0
        return sensor_lux * photons_per_lux_s_m2 * (self.pixel_pitch_um * 1e-6) ** 2 * band

    @property
    def white_electron_rate_per_s(self) -> float:
        """Electrons per second from a white render pixel: photon rate x QE."""
        return self.white_photon_rate_per_s * self.quantum_efficiency

    @property
    def adc_max_dn(self) -> int:
        return 2**self.adc_bits - 1

    @property
    def black_level_dn(self) -> float:
        return round(self.black_level_fraction * 2**self.adc_bits)

    @property
    def electrons_per_dn(self) -> float:
        """Conversion: the full well spans the ADC range above black."""
        return self.full_well_e / (self.adc_max_dn - self.black_level_dn)


#: Every source off: the identity.
IMAGING_IDEAL = ImagingConfig()

#: A small-UAV gimballed zoom camera (Sony IMX-class 1/3 inch colour CMOS,
#: 3.75 um pixels) on a landing approach in daylight: every source on.
#: Haze 15 km (a clear day's visibility is 10-20 km; 15 chosen); defocus
#: 0.6 px (MTF50 0.31 cycles/px, see ImagingConfig); rolling shutter
#: 30 us per line (chosen: a 30 fps sensor reading out over most of the
#: frame, e.g. 1080p30 HD timing 1/30 s / 1125 lines = 29.6 us); JPEG 90.
IMAGING_REALISTIC: ImagingConfig  # its values are the `realistic` profile's (landsim.profiles), set below

#: The paper's static bench: an industrial 1/3 inch interline CCD of 1292 x
#: 964 pixels of 3.75 um (Sony ICX445 class), monochrome (chosen: the target
#: is black and white; such cameras come in both versions), global shutter,
#: static (no motion blur), streaming raw 12-bit (no compression), at short
#: range indoors or outdoors (no haze). CCD figures from EMVA 1288
#: datasheets of Sony ICX CCD cameras (e.g. ICX625, Basler piA2400-17gm /
#: Point Grey GS3-PGE-50S5M: QE 0.47-0.57, temporal dark noise 8-13 e-,
#: saturation 5.9-7 ke-): QE 0.55, read noise 10 e-, full well 10 ke-
#: (chosen for the larger 3.75 um pixel), PRNU 0.5 %, DSNU 2 e- (chosen).
#: Lab lighting 2000 lx at f/4 with a 15 % lamp gradient and no cloud
#: shadows (chosen); exposure up to 50 ms; defocus 0.5 px (a fixed
#: machine-vision lens, chosen); lens distortion on (coefficients from the
#: caller).
IMAGING_PAPER_BENCH: ImagingConfig  # its values are the `paper-bench` profile's, set below


#: The image-formation parameters of a camera error profile (landsim.profiles)
#: that are ImagingConfig's under the same names.
IMAGING_KEYS = (
    "lighting_field", "illumination_gradient", "cloud_shadow_cover", "diffuse_fraction", "defocus_sigma_px",
    "motion_blur", "rolling_shutter_line_s", "scene_white_lux", "f_number", "sensor_model", "colour_filter",
    "quantum_efficiency", "full_well_e", "read_noise_e", "dark_current_e_per_s", "prnu_std", "dsnu_std_e", "adc_bits",
    "auto_exposure", "exposure_s", "max_exposure_s", "ae_target_level", "compression", "compression_quality",
)


def imaging_config(errors) -> ImagingConfig:
    """The :class:`ImagingConfig` of a camera error profile
    (:class:`landsim.profiles.CameraErrors`): its image-formation parameters,
    the haze (0 km = none) and the lens distortion (on when the profile's lens
    distorts; the coefficients come per frame)."""
    return ImagingConfig(
        haze_visibility_km=errors.haze_visibility_km if errors.haze_visibility_km > 0.0 else math.inf,
        distortion=errors.distortion_wide_pct != 0.0 or errors.distortion_tele_pct != 0.0,
        **{k: getattr(errors, k) for k in IMAGING_KEYS},
    )


def _presets():
    from landsim.profiles import PROFILES

    return imaging_config(PROFILES["realistic"]), imaging_config(PROFILES["paper-bench"])


IMAGING_REALISTIC, IMAGING_PAPER_BENCH = _presets()


# ----------------------------------------------------------- distortion model


def _dist5(dist, name: str) -> tuple[float, float, float, float, float]:
    """(k1, k2, p1, p2, k3) from 4 or 5 finite numbers (k3 = 0 if 4)."""
    try:
        d = tuple(float(x) for x in np.asarray(dist, dtype=float).reshape(-1))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be (k1, k2, p1, p2[, k3]), got {dist!r}") from exc
    if len(d) == 4:
        d = d + (0.0,)
    if len(d) != 5 or not all(math.isfinite(x) for x in d):
        raise ValueError(f"{name} must be 4 or 5 finite numbers (k1, k2, p1, p2[, k3]), got {dist!r}")
    return d


def _camera_matrix(K, name: str) -> np.ndarray:
    K = finite_array(K, (3, 3), name)
    if abs(K[0, 1]) > 1e-9 or abs(K[1, 0]) > 1e-9 or not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"{name} must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    return K


def _distort_normalised(x: np.ndarray, y: np.ndarray, dist) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's Brown-Conrady model on normalised coordinates:
    ``x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)``,
    ``y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y``."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)


def _undistort_normalised(xd: np.ndarray, yd: np.ndarray, dist, *, max_iter: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`_distort_normalised` by Newton's method (float64);
    NaN where it does not converge to 1e-13 or converges beyond the model's
    fold (Jacobian not positive definite)."""
    k1, k2, p1, p2, k3 = dist
    xd = np.asarray(xd, dtype=float)
    yd = np.asarray(yd, dtype=float)
    x, y = xd.copy(), yd.copy()
    done = np.zeros(x.shape, dtype=bool)
    for _ in range(max_iter):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        d_radial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r^2
        ex = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - xd
        ey = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - yd
        # Jacobian of the model, [[a, b], [b, c]]
        a = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x
        b = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y
        c = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x
        det = a * c - b * b
        with np.errstate(divide="ignore", invalid="ignore"):
            dx = (c * ex - b * ey) / det
            dy = (a * ey - b * ex) / det
        x = x - dx
        y = y - dy
        done = np.abs(dx) + np.abs(dy) < 1e-13
        if np.all(done | ~np.isfinite(dx)):
            break
    # the physical branch: the Jacobian is positive definite (near I), not beyond the fold
    bad = ~done | ~((a > 0.0) & (c > 0.0) & (det > 0.0))
    if np.any(bad):
        x = np.where(bad, np.nan, x)
        y = np.where(bad, np.nan, y)
    return x, y


def distort_points(uv_px: np.ndarray, K: np.ndarray, dist) -> np.ndarray:
    """Pinhole pixel coordinates (N, 2) to distorted ones (N, 2) (OpenCV's
    pixel convention and Brown-Conrady model, as ``cv2.projectPoints``):
    ``uv_d = K distort(K^-1 uv)``. ``dist`` = (k1, k2, p1, p2[, k3])."""
    K = _camera_matrix(K, "distort_points.K")
    d = _dist5(dist, "distort_points.dist")
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    x = (uv[:, 0] - K[0, 2]) / K[0, 0]
    y = (uv[:, 1] - K[1, 2]) / K[1, 1]
    xd, yd = _distort_normalised(x, y, d)
    return np.column_stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]])


def undistort_points(uv_px: np.ndarray, K: np.ndarray, dist) -> np.ndarray:
    """Distorted pixel coordinates (N, 2) to pinhole ones (N, 2): the exact
    inverse of :func:`distort_points` (Newton's method to 1e-13 in
    normalised units, unlike ``cv2.undistortPoints``' five fixed-point
    steps). NaN where the model has no inverse (beyond its fold)."""
    K = _camera_matrix(K, "undistort_points.K")
    d = _dist5(dist, "undistort_points.dist")
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    xd = (uv[:, 0] - K[0, 2]) / K[0, 0]
    yd = (uv[:, 1] - K[1, 2]) / K[1, 1]
    x, y = _undistort_normalised(xd, yd, d)
    return np.column_stack([K[0, 0] * x + K[0, 2], K[1, 1] * y + K[1, 2]])


def _upsampled_shape(node: dict, field: np.ndarray) -> tuple[int, int, int]:
    ny, nx = field.shape[:2]
    return (ny * node["s"], nx * node["s"], field.shape[2])


def _upsample(node: dict, field: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(ny, nx, 2) field on the nodes -> (h, w, 2) float32 on the lattice
    (``cv2.resize``, bilinear with exact float weights; into ``out``, of
    :func:`_upsampled_shape`, if given): a view."""
    s, pad, (h, w) = node["s"], node["pad"], node["shape"]
    ny, nx = field.shape[:2]
    big = cv2.resize(field.astype(np.float32), (nx * s, ny * s), dst=out, interpolation=cv2.INTER_LINEAR)
    return big[pad:pad + h, pad:pad + w]


def _interpolation_error_px(fields) -> float:
    """Bound of the bilinear interpolation error of node fields: one eighth
    of the largest second differences along each axis."""
    err = 0.0
    for f in fields:
        for c in range(f.shape[2]):
            a = f[..., c]
            err = max(err, (np.abs(np.diff(a, 2, axis=1)).max() + np.abs(np.diff(a, 2, axis=0)).max()) / 8.0)
    return err


# -------------------------------------------------------------- tone curves


def _srgb_decode(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _tone(x: np.ndarray, curve: str) -> np.ndarray:
    """Tone curve on linear [0, 1] -> display [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    if curve == "srgb":
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    if curve == "gamma2.2":
        return np.power(x, 1.0 / 2.2)
    return x


#: 8-bit sRGB code -> linear light (float32), the render's decoding.
_SRGB_TO_LINEAR = _srgb_decode(np.arange(256) / 255.0).astype(np.float32)
#: linear light in 1/65535 steps -> 8-bit sRGB (the round trip of every code is exact).
_LINEAR16_TO_SRGB = np.round(_tone(np.arange(65536) / 65535.0, "srgb") * 255.0).astype(np.uint8)


# ------------------------------------------------------------------- frames


@dataclass(frozen=True, eq=False)
class ImagedFrame:
    """What the camera delivers for one frame, and what to log."""

    image: np.ndarray  #: (H, W, 3) uint8 RGB (the input array itself when nothing changes it)
    exposure_s: float  #: exposure time [s] (sets the motion blur)
    gain: float  #: ISP gain (1 = none)
    mean_level: float  #: metered mean signal x gain, fraction of full scale (NaN if nothing meters it)
    motion_samples: int  #: remap samples per pixel along the streak (1: no streak drawn)
    max_streak_px: float  #: longest exposure streak in the image [px], over the grid of map nodes (0 without blur)
    _raw_lattices: tuple = ()  # ((rows, cols, step, DN uint16), ...) per raw plane

    @functools.cached_property
    def raw_dn(self) -> np.ndarray | None:
        """ADC output, uint16: (H, W) mosaic or mono, (H, W, 3) for ``"rgb"``;
        None without the sensor model (assembled on first access)."""
        if not self._raw_lattices:
            return None
        planes = []
        for lattices in self._raw_lattices:
            if len(lattices) == 1 and lattices[0][2] == 1:
                planes.append(lattices[0][3])
                continue
            h, w = self.image.shape[:2]
            plane = np.empty((h, w), np.uint16)
            for r0, c0, step, dn in lattices:
                plane[r0::step, c0::step] = dn
            planes.append(plane)
        return planes[0] if len(planes) == 1 else np.dstack(planes)


# ------------------------------------------------------------------- chain


#: Sensor sites: (row offset, column offset, step) of a lattice of pixels.
_ALL = (0, 0, 1)
#: RGGB Bayer mosaic: the colour plane that each site of a 2 x 2 cell samples, by (row, column) parity.
_BAYER_RGGB = ((0, 1), (1, 2))
#: The remap source keeps this many rows (or a multiple) above and below each
#: colour plane, copies of its edge rows (a Bayer mosaic is sampled from the
#: stacked planes in one remap: BORDER_REPLICATE of each plane).
_MARGIN_STEP_ROWS = 32
#: cv2.remap holds sampling positions as 16-bit integers: the stacked planes stay below this many rows.
_MAX_SOURCE_ROWS = 32000


class _Done:
    """A result computed at once: what a future's ``result()`` gives, without threads."""

    __slots__ = ("value",)

    def __init__(self, value) -> None:
        self.value = value

    def result(self):
        return self.value


class ImageChain:
    """One camera's image formation (module docstring), with its fixed
    patterns and auto-exposure state.

    Args:
        config: the sources and their parameters.
        width_px, height_px: image size (that of the renders; even).
        rng: draws the fixed patterns (PRNU, DSNU) and the lighting field,
            once, here.
        threads: worker threads for the colour planes, the halves of the
            remap, the sensor's row bands and the JPEG strips (1: none).
            The image does not depend on it, bit for bit.

    Attributes ``prnu`` and ``dsnu_e`` (per raw plane, (H, W) float32: gain
    factor and offset [e-]) and ``lighting`` ((H, W) irradiance factor) are
    the fixed patterns (None when their source is off). :meth:`close` ends
    the worker threads.
    """

    def __init__(self, config: ImagingConfig, *, width_px: int, height_px: int, rng: np.random.Generator,
                 threads: int = 2) -> None:
        if not isinstance(config, ImagingConfig):
            raise TypeError(f"ImageChain: config must be an ImagingConfig, got {type(config).__name__}")
        for name, value in (("width_px", width_px), ("height_px", height_px)):
            if not isinstance(value, (int, np.integer)) or not 16 <= value <= 8192 or value % 2:
                raise ValueError(f"ImageChain: {name} must be an even integer in 16..8192, got {value!r}")
        if not isinstance(threads, int) or not 1 <= threads <= 16:
            raise ValueError(f"ImageChain: threads must be an integer in 1..16, got {threads!r}")
        generator(rng)
        self.config = cfg = config
        self.width_px = W = int(width_px)
        self.height_px = H = int(height_px)
        self._threads = threads
        self._pool: ThreadPoolExecutor | None = None
        self._mono = cfg.sensor_model and cfg.colour_filter == "mono"
        self._bayer = cfg.sensor_model and cfg.colour_filter == "bayer"
        # the optical (colour) planes, and what each raw plane samples: a colour
        # plane at every site, or (None) the RGGB mosaic's plane at each site
        self._n_colours = 1 if self._mono else 3
        self._raw_colours: tuple = (None,) if self._bayer else (0,) if self._mono else (0, 1, 2)
        n_raw = len(self._raw_colours)
        # noise blocks (raw plane, first row, end row): row bands of a single raw plane, or the planes;
        # the frame's generator draws one seed per Bayer lattice or colour plane (or one for mono)
        edges = [2 * round(H * b / 8) for b in range(5)] if n_raw == 1 else [0, 2 * round(H / 4), H]
        self._half = edges[len(edges) // 2]  # the phases' two halves of rows: rows < this, the rest
        self._blocks = tuple((j, a, z) for j in range(n_raw) for a, z in itertools.pairwise(edges))
        self._n_seeds = 4 if self._bayer else n_raw
        fpn_rng, light_rng = rng.spawn(2)
        shape = (H, W)
        self.prnu: tuple[np.ndarray, ...] | None = None
        self.dsnu_e: tuple[np.ndarray, ...] | None = None
        if cfg.sensor_model:
            self.prnu = tuple((1.0 + cfg.prnu_std * fpn_rng.standard_normal(shape)).astype(np.float32) for _ in range(n_raw))
            self.dsnu_e = tuple((cfg.dsnu_std_e * fpn_rng.standard_normal(shape)).astype(np.float32) for _ in range(n_raw))
            # DSNU and the black level as the ADC's per-pixel offset [DN]
            self._adc_offset = [cv2.addWeighted(d, 1.0 / cfg.electrons_per_dn, d, 0.0, float(cfg.black_level_dn))
                                for d in self.dsnu_e]
        self.lighting: np.ndarray | None = None
        if cfg.lighting_field:
            self.lighting = _lighting_field(cfg, W, H, light_rng)
            self._lighting_minus_1 = self.lighting - np.float32(1.0)
        # airlight in the optical planes (linear)
        airlight = _srgb_decode(np.asarray(cfg.airlight_rgb, dtype=float) / 255.0)
        self._airlight = (float(np.dot(_LUMA_RGB, airlight)),) if self._mono else tuple(float(a) for a in airlight)
        self._next_exposure: tuple[float, float] | None = None
        self._node_cache: dict = {}
        self._node_key = None
        self._node_spacing_px: dict = {}
        self._ray_cache: dict = {}
        self._tone_lut: tuple[float, np.ndarray] | None = None
        self._buffers: dict = {}
        # the remap source: the colour planes stacked (with margins for the mosaic)
        self._margin = _MARGIN_STEP_ROWS if self._bayer else 0
        self._stack: np.ndarray | None = None
        self._offsets: np.ndarray | None = None
        self._clamp_rows = False

    # -- public ---------------------------------------------------------------

    def restart(self) -> None:
        """Forget the auto-exposure state (a new episode); fixed patterns stay."""
        self._next_exposure = None

    def close(self) -> None:
        """End the worker threads (idempotent; a later :meth:`apply` starts them again)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __del__(self) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)

    def row_time_offset_s(self, row: float | np.ndarray) -> float | np.ndarray:
        """Mid-exposure time of sensor row ``row`` relative to the render's
        instant (the centre row's mid-exposure) [s]."""
        return (np.asarray(row, dtype=float) - (self.height_px - 1) / 2.0) * self.config.rolling_shutter_line_s

    def apply(
        self,
        rgb: np.ndarray,
        *,
        depth_m: np.ndarray | None,
        K: np.ndarray,
        dist,
        rate_C_radps: np.ndarray,
        vel_C_mps: np.ndarray,
        rng: np.random.Generator,
    ) -> ImagedFrame:
        """Image the render ``rgb`` ((H, W, 3) uint8 sRGB, pinhole ``K``).

        Args:
            rgb: the render.
            depth_m: (H, W) depth along the optical axis [m] of each render
                pixel, 0 where there is no geometry (infinitely far), as
                ``Renderer.render(..., return_depth=True)`` returns; needed
                for haze, and for motion with a non-zero ``vel_C_mps``.
                None: no depth (the lighting field then covers every pixel).
            K: (3, 3) intrinsics of the render and of the camera.
            dist: (k1, k2, p1, p2[, k3]) Brown-Conrady coefficients of the
                lens now (OpenCV's model), or None: no distortion.
            rate_C_radps: (3,) angular velocity of the camera w.r.t. the
                world, in C [rad/s].
            vel_C_mps: (3,) velocity of the optical centre w.r.t. the world,
                in C [m/s].
            rng: the frame's noise (one integer per sensor lattice is drawn
                when the sensor model is on).
        """
        cfg = self.config
        H, W = self.height_px, self.width_px
        if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.shape != (H, W, 3):
            raise ValueError(f"ImageChain.apply: rgb must be a ({H}, {W}, 3) uint8 array")
        K = _camera_matrix(K, "ImageChain.apply.K")
        w_C = vector(rate_C_radps, 3, "ImageChain.apply.rate_C_radps")
        v_C = vector(vel_C_mps, 3, "ImageChain.apply.vel_C_mps")
        generator(rng)
        depth = None
        if depth_m is not None:
            depth = np.asarray(depth_m, dtype=np.float32)
            if depth.shape != (H, W):
                raise ValueError(f"ImageChain.apply: depth_m must have shape ({H}, {W}), got {depth.shape}")
        d5 = None
        if cfg.distortion and dist is not None:
            d5 = _dist5(dist, "ImageChain.apply.dist")
            d5 = d5 if any(d5) else None
        if cfg.haze and depth is None:
            raise ValueError("ImageChain.apply: haze needs depth_m")
        moving = (cfg.motion_blur or cfg.rolling_shutter) and bool(np.any(w_C) or np.any(v_C))
        if moving and np.any(v_C) and depth is None:
            raise ValueError("ImageChain.apply: motion with a non-zero vel_C_mps needs depth_m")

        exposure_s, gain = self._exposure_for_frame()
        if not cfg.changes_image:
            level = math.nan
            if cfg.auto_exposure:
                exposure_s, gain, level = self._meter_unchanged(rgb, exposure_s, gain)
            return ImagedFrame(image=rgb, exposure_s=exposure_s, gain=gain, mean_level=level,
                               motion_samples=1, max_streak_px=0.0)

        if (cfg.haze or cfg.lighting_field or cfg.defocus_sigma_px > 0.0 or moving or d5 is not None
                or cfg.sensor_model):
            return self._form(rgb, depth_m=depth, K=K, dist=d5, w_C=w_C if moving else None, v_C=v_C,
                              exposure_s=exposure_s, gain=gain, rng=rng)  # (compressed there)
        # compression only
        return ImagedFrame(image=self._compress(rgb), exposure_s=exposure_s, gain=gain, mean_level=math.nan,
                           motion_samples=1, max_streak_px=0.0)

    def _form(self, rgb, *, depth_m, K, dist, w_C, v_C, exposure_s, gain, rng) -> ImagedFrame:
        """Optics, sensor, ISP and compression (``w_C`` None: no motion to
        draw). In phases on the worker threads: the optics (the sampling maps
        made meanwhile), then the sampling and the sensor in two halves of
        rows, then the ISP and JPEG in two strips."""
        cfg = self.config
        H, W = self.height_px, self.width_px
        halves = ((0, self._half), (self._half, H))
        optics = self._optics(rgb, depth_m, K)
        if cfg.auto_exposure and self._next_exposure is None:
            self._wait(optics)
            exposure_s, gain = self._first_exposure(self._colour_planes())  # meters its own optical image
        # where the sensor's sites sample the render (module docstring)
        sampling, motion_samples, max_streak_px = self._sampling(optics, K=K, dist=dist, depth=depth_m, w_C=w_C,
                                                                 v_C=v_C, exposure_s=exposure_s)
        self._wait(optics)
        planes = self._colour_planes()
        if sampling is not None and self._bayer:
            self._fill_margins()
        optical = ([self._buffer(("optical", j), (H, W)) for j in range(len(self._raw_colours))]
                   if sampling is not None or self._bayer else [planes[c] for c in self._raw_colours])
        raw_lattices = ()
        if cfg.sensor_model:
            seeds = [int(x) for x in rng.integers(0, 2**31 - 1, self._n_seeds)]
            if len(seeds) != len(self._blocks):  # a seed per noise block from them
                seeds = [int(x) & 0x7FFFFFFF for x in np.random.SeedSequence(seeds).generate_state(len(self._blocks))]
            self._tone_table(gain)
            dn = [np.empty((H, W), np.uint16) for _ in self._raw_colours]  # the frame's raw data
            toned = [self._buffer(("toned", j), (H, W), np.uint8) for j in range(len(self._raw_colours))]

            def lane(rows: tuple[int, int]) -> float:
                self._sample_rows(rows, planes, optical, sampling, n_samples=motion_samples, exposure_s=exposure_s)
                total = 0.0
                for b, (j, r0, r1) in enumerate(self._blocks):
                    if rows[0] <= r0 < rows[1]:
                        total += self._expose(b, optical[j][r0:r1], raw=j, rows=(r0, r1), dn=dn[j][r0:r1],
                                              toned=toned[j][r0:r1], exposure_s=exposure_s, seed=seeds[b])
                return total

            dn_sum = math.fsum(self._map(lane, halves))
            black = cfg.black_level_dn
            raw_level = (dn_sum / (len(dn) * H * W) - black) / (cfg.adc_max_dn - black)
            image = self._isp(toned)
            raw_lattices = tuple(((0, 0, 1, d),) for d in dn)
        else:  # an ideal sensor: the optical image, encoded as the render was
            image = np.empty((H, W, 3), np.uint8)

            def lane(rows: tuple[int, int]) -> float:
                r0, r1 = rows
                self._sample_rows(rows, planes, optical, sampling, n_samples=motion_samples, exposure_s=exposure_s)
                cv2.merge([np.take(_LINEAR16_TO_SRGB, _to_index16(p[r0:r1])) for p in optical], dst=image[r0:r1])
                return math.fsum(cv2.sumElems(p[r0:r1])[0] for p in optical)

            mean = math.fsum(self._map(lane, halves)) / (len(optical) * H * W)
            raw_level = min(self._level_per_exposure(mean) * exposure_s, 1.0)
            if cfg.compression != "none":
                image = self._compress(image)
        level = raw_level * gain
        if cfg.auto_exposure:
            self._next_exposure = self._exposure_after(level, exposure_s, gain)
        return ImagedFrame(image=image, exposure_s=exposure_s, gain=gain, mean_level=level,
                           motion_samples=motion_samples, max_streak_px=max_streak_px, _raw_lattices=raw_lattices)

    # -- threads --------------------------------------------------------------

    def _submit(self, fn, items) -> list:
        """Start ``fn(x)`` for each of ``items`` on the worker threads (with
        one thread: run them now); :meth:`_wait` collects the results."""
        items = list(items)
        if self._threads == 1:
            return [_Done(fn(x)) for x in items]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=self._threads, thread_name_prefix="imaging")
        return [self._pool.submit(fn, x) for x in items]

    @staticmethod
    def _wait(pending: list) -> list:
        return [p.result() for p in pending]

    def _map(self, fn, items) -> list:
        """``[fn(x) for x in items]``, on the worker threads when there are several."""
        items = list(items)
        return [fn(x) for x in items] if len(items) < 2 else self._wait(self._submit(fn, items))

    # -- exposure ---------------------------------------------------------------

    def _exposure_for_frame(self) -> tuple[float, float]:
        cfg = self.config
        if not cfg.auto_exposure:
            return cfg.exposure_s, cfg.gain
        if self._next_exposure is None:
            return cfg.max_exposure_s, cfg.min_gain  # the first frame replaces it by its own metering
        return self._next_exposure

    def _split_exposure(self, exposure_gain: float) -> tuple[float, float]:
        """Exposure first, then gain, within the limits."""
        cfg = self.config
        exposure_s = float(np.clip(exposure_gain / cfg.min_gain, cfg.min_exposure_s, cfg.max_exposure_s))
        gain = float(np.clip(exposure_gain / exposure_s, cfg.min_gain, cfg.max_gain))
        return exposure_s, gain

    def _level_per_exposure(self, mean_linear: float) -> float:
        """Raw level (fraction of full scale) per second of exposure."""
        cfg = self.config
        return mean_linear * cfg.white_electron_rate_per_s / cfg.full_well_e

    def _first_exposure(self, planes: list[np.ndarray]) -> tuple[float, float]:
        means = [cv2.mean(p)[0] for p in planes]
        mean = means[0] if len(means) == 1 else (
            (means[0] + 2.0 * means[1] + means[2]) / 4.0 if self._bayer else float(np.mean(means)))
        rate = self._level_per_exposure(mean)
        return self._split_exposure(self.config.ae_target_level / rate if rate > 0.0 else math.inf)

    def _exposure_after(self, level: float, exposure_s: float, gain: float) -> tuple[float, float]:
        """Next frame's exposure and gain from this frame's metered level:
        ``exposure x gain <- exposure x gain x target / level``."""
        goal = exposure_s * gain * self.config.ae_target_level / level if level > 0.0 else math.inf
        return self._split_exposure(goal)

    def _meter_unchanged(self, rgb: np.ndarray, exposure_s: float, gain: float) -> tuple[float, float, float]:
        """Auto-exposure for a frame whose pixels no source changes: metering only."""
        planes = [cv2.LUT(c, _SRGB_TO_LINEAR) for c in cv2.split(rgb)]
        if self._next_exposure is None:
            exposure_s, gain = self._first_exposure(planes)
        mean = float(np.mean([cv2.mean(p)[0] for p in planes]))
        level = min(self._level_per_exposure(mean) * exposure_s, 1.0) * gain
        self._next_exposure = self._exposure_after(level, exposure_s, gain)
        return exposure_s, gain, level

    # -- optics -----------------------------------------------------------------

    def _haze_exponent(self, K: np.ndarray) -> np.ndarray:
        """``-3.912 / V x range / depth`` of each render pixel, range / depth =
        sqrt(1 + x^2 + y^2) (float32), cached per K."""
        key = K.tobytes()
        if key not in self._ray_cache:
            x = ((np.arange(self.width_px) - K[0, 2]) / K[0, 0]).astype(np.float32)
            y = ((np.arange(self.height_px) - K[1, 2]) / K[1, 1]).astype(np.float32)
            e = np.add.outer(np.float32(1.0) + y * y, x * x)
            cv2.sqrt(e, dst=e)
            e *= np.float32(-KOSCHMIEDER / (self.config.haze_visibility_km * 1e3))
            self._ray_cache = {key: e}
        return self._ray_cache[key]

    def _colour_planes(self) -> list[np.ndarray]:
        """The optical planes (R, G, B, or the luminance), (H, W) float32 views
        of the remap source: the planes stacked with ``_margin`` rows above
        and below each."""
        H, W, M = self.height_px, self.width_px, self._margin
        if self._stack is None:
            self._stack = np.empty((self._n_colours * (H + 2 * M), W), np.float32)
        return [self._stack[k * (H + 2 * M) + M:k * (H + 2 * M) + M + H] for k in range(self._n_colours)]

    def _optics(self, rgb, depth, K) -> list:
        """Start the optics on the worker threads: the render in linear light
        (R, G, B, or the luminance for a mono sensor) through haze, ``L t E +
        A (1 - t)`` (t the transmission, E the lighting field, A the
        airlight), and defocus, into :meth:`_colour_planes` (overwritten by
        the next frame). First the channels and the haze and lighting
        factors in two halves of rows, then the planes, one a task (the third
        in this thread); without defocus each in two halves of rows. Returns
        the pending tasks (:meth:`_wait`)."""
        cfg = self.config
        H, W = self.height_px, self.width_px
        shape = (H, W)
        buf = self._buffer
        halves = ((0, self._half), (self._half, H))
        channels = [buf(("channel", c), shape, np.uint8) for c in range(3)]
        haze, lighting = cfg.haze, cfg.lighting_field
        factor = weight = None
        if haze:
            factor, weight = buf("transmission", shape), buf("1 - t", shape)
        elif lighting:
            factor = self.lighting if depth is None else buf("factor", shape)
        exponent = self._haze_exponent(K) if haze else None

        def prepare(rows: tuple[int, int]) -> None:
            r0, r1 = rows
            cv2.split(rgb[r0:r1], [ch[r0:r1] for ch in channels])
            if factor is None or factor is self.lighting:
                return
            d = depth[r0:r1]
            ground = None
            if cv2.minMaxLoc(d)[0] <= 0.0:  # there is sky (depth 0): 1 where there is geometry, 0 for the sky
                ground = cv2.threshold(d, 0.0, 1.0, cv2.THRESH_BINARY, dst=buf(("ground", r0), d.shape))[1]
            f = factor[r0:r1]
            if haze:
                # t = exp(-3.912 d / V), range d = Z sqrt(1 + x^2 + y^2); t = 0 for the sky (infinitely far)
                cv2.exp(cv2.multiply(d, exponent[r0:r1], dst=f), dst=f)
                if ground is not None:
                    cv2.multiply(f, ground, dst=f)
                cv2.addWeighted(f, -1.0, f, 0.0, 1.0, dst=weight[r0:r1])
                if lighting:
                    cv2.multiply(f, self.lighting[r0:r1], dst=f)  # the sky has t = 0 already
            elif ground is not None:  # shadows fall on the ground, not on the sky: 1 + (E - 1) [depth > 0]
                cv2.add(cv2.multiply(self._lighting_minus_1[r0:r1], ground, dst=f), 1.0, dst=f)
            else:
                f[...] = self.lighting[r0:r1]

        blur = cfg.defocus_sigma_px > 0.0
        r = max(1, math.ceil(3.0 * cfg.defocus_sigma_px)) if blur else 0
        planes = self._colour_planes()

        def plane(job: tuple[int, tuple[int, int]]) -> None:  # rows r0:r1 of colour plane c (all if blurred)
            c, (r0, r1) = job
            if self._mono:
                lin = [cv2.LUT(channels[k][r0:r1], _SRGB_TO_LINEAR, dst=buf(("linear", k, r0), (r1 - r0, W)))
                       for k in range(3)]
                p = cv2.addWeighted(lin[0], _LUMA_RGB[0], lin[1], _LUMA_RGB[1], 0.0, dst=lin[0])
                p = cv2.addWeighted(p, 1.0, lin[2], _LUMA_RGB[2], 0.0, dst=lin[1] if blur else planes[0][r0:r1])
            else:
                p = cv2.LUT(channels[c][r0:r1], _SRGB_TO_LINEAR,
                            dst=buf(("linear", c, r0), (r1 - r0, W)) if blur else planes[c][r0:r1])
            if factor is not None:
                cv2.multiply(p, factor[r0:r1], dst=p)
                if weight is not None:
                    cv2.scaleAdd(weight[r0:r1], self._airlight[c], p, dst=p)
            if blur:
                cv2.GaussianBlur(p, (2 * r + 1, 2 * r + 1), cfg.defocus_sigma_px, dst=planes[c],
                                 borderType=cv2.BORDER_REPLICATE)

        self._map(prepare, halves)
        if not blur:
            return self._submit(plane, [(c, h) for c in range(self._n_colours) for h in halves])
        pending = self._submit(plane, [(c, (0, H)) for c in range(self._n_colours - 1)])
        if self._mono:
            return self._submit(plane, [(0, (0, H))])
        pending.append(_Done(plane((2, (0, H)))))  # the third plane here, meanwhile
        return pending

    def _buffer(self, key, shape: tuple[int, ...], dtype=np.float32) -> np.ndarray:
        """A work array of the chain, kept from frame to frame: OpenCV writes
        into it instead of a fresh array (whose first touch costs a page
        fault per 4 kB: ~30 % of the chain's time at 1.25 Mpx)."""
        b = self._buffers.get(key)
        if b is None or b.shape != shape or b.dtype != dtype:
            b = self._buffers[key] = np.empty(shape, dtype)
        return b

    # -- where the sensor sites sample the render -------------------------------

    def _sensor_maps(self, site_sets, *, K, dist, depth, w_C, v_C, exposure_s):
        """Per lattice of sensor sites, the sampling map of the render at the
        render instant (rolling-shutter shifted: ``q - F t_row``) and the flow
        F [px/s], on a grid of nodes (module docstring); with the number of
        samples along the streak and the longest streak [px]. None for the
        maps when there is nothing to resample.

        The grid spacing is halved from 32 px (to 4 px at least) until the
        bilinear interpolation error bound of the fields (one eighth of their
        largest second difference, the streak's half length included) is
        below 0.004 px."""
        cfg = self.config
        moving = w_C is not None
        specs: dict = {}
        streak_px = shift_px = 0.0
        for sites in site_sets:
            s_px = self._node_spacing_px.get(sites, 32)  # start from the last spacing that did
            while True:
                node = self._nodes(K, dist, sites, s_px)
                m0, flow = node["q"], None
                if moving:
                    flow = self._node_flow_px_s(node, K, w_C, v_C, depth)
                    if cfg.rolling_shutter:
                        m0 = m0 - flow * node["t_row_s"][..., None]
                fields = [m0] + ([flow * (exposure_s / 2.0)] if moving and cfg.motion_blur else [])
                if _interpolation_error_px(fields) <= _MAP_TOLERANCE_PX or s_px <= 4:
                    break
                s_px //= 2
            self._node_spacing_px[sites] = s_px
            specs[sites] = (node, m0, flow)
            if moving:
                inside = node["inside"]
                speed = np.hypot(flow[..., 0], flow[..., 1])[inside]
                streak_px = max(streak_px, float(speed.max()) * exposure_s) if cfg.motion_blur else 0.0
                if cfg.rolling_shutter:
                    shift_px = max(shift_px, float((speed * np.abs(node["t_row_s"][inside])).max()))
        n_samples = _n_samples(streak_px, cfg.motion_blur_max_samples) if moving and cfg.motion_blur else 1
        if moving and n_samples == 1 and shift_px < _NEGLIGIBLE_SHIFT_PX:
            if dist is None:
                return None, 1, streak_px
            return self._sensor_maps(site_sets, K=K, dist=dist, depth=None, w_C=None, v_C=v_C,
                                     exposure_s=exposure_s)[0], 1, streak_px
        return specs, n_samples, streak_px

    def _nodes(self, K: np.ndarray, dist, sites, s_px: int) -> dict:
        """Grid nodes of one lattice of sensor sites, ``s_px`` apart, placed
        for ``cv2.resize`` (node i at upsampled index i s + (s - 1) / 2 - pad,
        one node beyond the lattice on every side): site coordinates, their
        undistorted points q (exact), normalised pinhole coordinates and row
        times; cached per (K, dist), the last one only."""
        key = (K.tobytes(), dist)
        if self._node_key != key:
            self._node_cache, self._node_key = {}, key
        if (sites, s_px) not in self._node_cache:
            r0, c0, step = sites
            h, w = len(range(r0, self.height_px, step)), len(range(c0, self.width_px, step))
            s = s_px // step  # in lattice steps
            pad = s
            nx, ny = (w + 2 * pad + s - 1) // s + 1, (h + 2 * pad + s - 1) // s + 1
            U, V = np.meshgrid(c0 + step * (np.arange(nx) * s + (s - 1) / 2.0 - pad),
                               r0 + step * (np.arange(ny) * s + (s - 1) / 2.0 - pad))
            fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
            x, y = (U - cx) / fx, (V - cy) / fy
            if dist is not None:
                x, y = _undistort_normalised(x, y, dist)
                if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
                    raise ValueError(f"distortion {dist} has no inverse over the image and a margin of {s_px} px "
                                     "(the model folds over)")
            self._node_cache[sites, s_px] = {
                "sites": sites, "s": s, "pad": pad, "shape": (h, w), "U": U, "V": V, "x": x, "y": y,
                "q": np.dstack([fx * x + cx, fy * y + cy]),
                "inside": (U >= 0) & (U <= self.width_px - 1) & (V >= 0) & (V <= self.height_px - 1),
                "t_row_s": (V - (self.height_px - 1) / 2.0) * self.config.rolling_shutter_line_s,
            }
        return self._node_cache[sites, s_px]

    def _node_flow_px_s(self, node: dict, K: np.ndarray, w_C, v_C, depth) -> np.ndarray:
        """(ny, nx, 2) image-plane velocity [px/s] of the scene point seen at
        each node (camera rotating at w and moving at v, in C; static scene):
        ``x' = (x vz - vx) / Z + x y wx - (1 + x^2) wy + y wz``,
        ``y' = (y vz - vy) / Z + (1 + y^2) wx - x y wy - x wz``, (u', v') = (fx x', fy y')."""
        x, y = node["x"], node["y"]
        wx, wy, wz = (float(c) for c in w_C)
        vx, vy, vz = (float(c) for c in v_C)
        x_dot = x * y * wx - (1.0 + x * x) * wy + y * wz
        y_dot = (1.0 + y * y) * wx - x * y * wy - x * wz
        if depth is not None and (vx or vy or vz):
            inv_z = self._node_inverse_depth(node, depth)
            x_dot = x_dot + (x * vz - vx) * inv_z
            y_dot = y_dot + (y * vz - vy) * inv_z
        return np.dstack([K[0, 0] * x_dot, K[1, 1] * y_dot])

    def _node_inverse_depth(self, node: dict, depth: np.ndarray) -> np.ndarray:
        """1/Z of the render at the nodes' undistorted points (0 for the sky):
        of the bilinear depth, or of the nearest pixel's next to the sky or a
        depth edge (> 5 % apart); at nodes beyond the image, extrapolated
        linearly from the two nearest inside (1/Z of a plane is affine in the
        image: exact for the ground)."""
        q = node["q"].astype(np.float32)
        z_linear = cv2.remap(depth, q[..., 0], q[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        z_nearest = cv2.remap(depth, q[..., 0], q[..., 1], cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        z = np.where(np.abs(z_linear - z_nearest) <= 0.05 * z_nearest, z_linear, z_nearest).astype(float)
        inv_z = np.divide(1.0, z, out=np.zeros_like(z), where=z > 0.0)
        cols = np.flatnonzero((node["U"][0] >= 0) & (node["U"][0] <= self.width_px - 1))
        rows = np.flatnonzero((node["V"][:, 0] >= 0) & (node["V"][:, 0] <= self.height_px - 1))
        for axis, inside in ((1, cols), (0, rows)):
            a = np.moveaxis(inv_z, axis, 0)  # a view: extrapolate along axis 0 of it
            first, last = inside[0], inside[-1]
            for i in range(first - 1, -1, -1):
                a[i] = 2.0 * a[i + 1] - a[i + 2]
            for i in range(last + 1, a.shape[0]):
                a[i] = 2.0 * a[i - 1] - a[i - 2]
        return np.maximum(inv_z, 0.0)

    def _sampling(self, optics: list, *, K, dist, depth, w_C, v_C, exposure_s: float) -> tuple:
        """The sensor's sampling maps (:meth:`_sampling_maps`; None: the
        pinhole image at the pixel centres), the samples along the streak and
        the longest streak [px]; for a Bayer mosaic the margins of the
        stacked planes widened first if the maps reach beyond them (after
        the ``optics`` tasks, whose planes are copied)."""
        if dist is None and w_C is None:
            return None, 1, 0.0
        maps, n_samples, streak_px = self._sensor_maps([_ALL], K=K, dist=dist, depth=depth, w_C=w_C, v_C=v_C,
                                                       exposure_s=exposure_s)
        if maps is None:
            return None, n_samples, streak_px
        spec = maps[_ALL]
        if self._bayer:
            need = self._margin_needed(spec, n_samples=n_samples, exposure_s=exposure_s)
            if need > self._margin:
                self._wait(optics)
                self._widen_margin(need)
            self._clamp_rows = need > self._margin
        return self._sampling_maps(spec, n_samples=n_samples), n_samples, streak_px

    def _fill_margins(self) -> None:
        """The margins of the stacked planes: copies of each plane's edge rows."""
        H, M, s = self.height_px, self._margin, self._stack
        for k in range(self._n_colours):
            top = k * (H + 2 * M) + M
            s[top - M:top] = s[top]
            s[top + H:top + H + M] = s[top + H - 1]

    def _margin_needed(self, spec, *, n_samples: int, exposure_s: float) -> float:
        """Rows beyond the image that the map samples (+ 2): the maps are
        bilinear in their nodes, so the nodes bound them."""
        _, m0, flow = spec
        y = m0[..., 1]
        reach = np.abs(flow[..., 1]) * (exposure_s / 2.0) if flow is not None and n_samples > 1 else 0.0
        return max(0.0, -float(np.min(y - reach)), float(np.max(y + reach)) - (self.height_px - 1)) + 2.0

    def _widen_margin(self, need: float) -> None:
        """Margins of at least ``need`` rows for the stacked planes (a new
        stack, the planes copied), up to the largest that cv2.remap
        addresses (beyond it :meth:`_sampling_maps` clamps the sampled rows
        to the margins)."""
        limit = (_MAX_SOURCE_ROWS // self._n_colours - self.height_px) // 2
        margin = min(limit, _MARGIN_STEP_ROWS * math.ceil(need / _MARGIN_STEP_ROWS))
        if margin > self._margin:
            planes = self._colour_planes()
            self._margin, self._stack, self._offsets = margin, None, None
            for p, q in zip(planes, self._colour_planes()):
                q[...] = p

    def _bayer_offsets(self) -> np.ndarray:
        """(H, W) float32: the first row, in the stacked planes, of the colour
        plane that each site samples (for the current margins)."""
        if self._offsets is None:
            H, W, M = self.height_px, self.width_px, self._margin
            off = np.empty((H, W), np.float32)
            for r, colours in enumerate(_BAYER_RGGB):
                for c, colour in enumerate(colours):
                    off[r::2, c::2] = colour * (H + 2 * M) + M
            self._offsets = off
        return self._offsets

    def _upsampled_xy(self, node: dict, field: np.ndarray, name) -> tuple[np.ndarray, np.ndarray]:
        """The two components of a (ny, nx, 2) node field upsampled to the
        sites ((H, W) float32 views of work arrays, as :func:`_upsample`)."""
        return tuple(_upsample(node, np.ascontiguousarray(field[..., k]),
                               out=self._buffer((name, k), _upsampled_shape(node, field)[:2]))
                     for k in range(2))

    def _sampling_maps(self, spec, *, n_samples: int) -> tuple:
        """The sensor's sampling map at the render instant (x, y: (H, W)
        float32; for a Bayer mosaic, y in the stacked planes) and, for a
        motion streak, the flow (x, y) [px/s] (else None); the map of work
        arrays, or cached when static."""
        node, m0, flow = spec
        H = self.height_px
        offsets = self._bayer_offsets() if self._bayer else None
        clamp = offsets is not None and self._clamp_rows
        margin = self._margin

        def into_stack(y: np.ndarray) -> np.ndarray:  # (in place) rows of the stacked planes
            if clamp:  # rows beyond the margins onto their last one: the same values (BORDER_REPLICATE)
                np.clip(y, 1.0 - margin, H + margin - 2.0, out=y)
            if offsets is not None:
                cv2.add(y, offsets, dst=y)
            return y

        if flow is None:  # a static map: upsampled once
            key = ("map", None if offsets is None else margin)
            if key not in node:
                x, y = (np.ascontiguousarray(v) for v in self._upsampled_xy(node, m0, "m0"))
                node[key] = (x, into_stack(y))
            return node[key], None, None
        x, y = self._upsampled_xy(node, m0, "m0")
        if n_samples == 1:
            return (x, into_stack(y)), None, None
        flow = self._upsampled_xy(node, flow, "flow")
        if not clamp:  # the samples' rows shifted into the stack with the map's (the flow is the same)
            return (x, into_stack(y)), flow, (None, False, margin)
        return (x, y), flow, (offsets, clamp, margin)

    def _sample_rows(self, rows: tuple[int, int], planes: list[np.ndarray], optical: list[np.ndarray], sampling,
                     *, n_samples: int, exposure_s: float) -> None:
        """Rows ``r0:r1`` of the optical image at the sensor's sites, into
        ``optical`` (per raw plane): the pinhole image at the pixel centres
        (``sampling`` None), or the mean of the bilinear samples at ``m0 - F
        t_j`` over the exposure times t_j (midpoint rule) -- for a Bayer
        mosaic one remap of the stacked colour planes, each site's map
        shifted to the rows of the plane it samples (their margins of edge
        rows keep each plane's BORDER_REPLICATE)."""
        r0, r1 = rows
        if sampling is None:
            if self._bayer:
                mosaic = optical[0]
                for r, colours in enumerate(_BAYER_RGGB):
                    for c, colour in enumerate(colours):
                        mosaic[r0 + r:r1:2, c::2] = planes[colour][r0 + r:r1:2, c::2]
            return
        (mx, my), flow, stacking = sampling
        mx, my = mx[r0:r1], my[r0:r1]
        sources = [self._stack] if self._bayer else [planes[c] for c in self._raw_colours]

        def remap(src: np.ndarray, x: np.ndarray, y: np.ndarray, dst: np.ndarray) -> np.ndarray:
            return cv2.remap(src, x, y, cv2.INTER_LINEAR, dst=dst, borderMode=cv2.BORDER_REPLICATE)

        if flow is None:
            for src, out in zip(sources, optical):
                remap(src, mx, my, out[r0:r1])
            return
        (fx, fy), (offsets, clamp, margin) = flow, stacking
        fx, fy = fx[r0:r1], fy[r0:r1]
        H = self.height_px
        sx, sy = (self._buffer(("map", k, r0), mx.shape) for k in range(2))
        sample = self._buffer(("sample", r0), mx.shape)
        for j in range(n_samples):
            # the scene point seen at q at the render instant is at q + F t_j at t_j
            tau = exposure_s * ((j + 0.5) / n_samples - 0.5)
            cv2.scaleAdd(fx, -tau, mx, dst=sx)
            cv2.scaleAdd(fy, -tau, my, dst=sy)
            if clamp:
                np.clip(sy, 1.0 - margin, H + margin - 2.0, out=sy)
            if offsets is not None:
                cv2.add(sy, offsets[r0:r1], dst=sy)
            for src, out in zip(sources, optical):
                if j == 0:
                    remap(src, sx, sy, out[r0:r1])
                else:
                    cv2.add(out[r0:r1], remap(src, sx, sy, sample), dst=out[r0:r1])
        for out in optical:
            cv2.multiply(out[r0:r1], 1.0 / n_samples, dst=out[r0:r1])

    # -- sensor and ISP -----------------------------------------------------------

    def _expose(self, b: int, optical: np.ndarray, *, raw: int, rows: tuple[int, int], dn: np.ndarray,
                toned: np.ndarray, exposure_s: float, seed: int) -> float:
        """Optical image (linear) of noise block ``b`` (rows of raw plane
        ``raw``) -> ADC output (into ``dn``, uint16) and its tone-mapped 8 bit
        (into ``toned``); returns the sum of the DN. In DN units: signal
        ``S = linear x white rate x exposure x PRNU / (e- per DN)``, noise
        ``sqrt(S / (e- per DN) + (dark + read^2) / (e- per DN)^2) xi``."""
        cfg = self.config
        r0, r1 = rows
        dn_per_e = 1.0 / cfg.electrons_per_dn
        dark_e = cfg.dark_current_e_per_s * exposure_s
        # mean signal [DN]: linear x white rate x exposure x PRNU
        signal = cv2.multiply(optical, self.prnu[raw][r0:r1], dst=self._buffer(("signal", b), optical.shape),
                              scale=cfg.white_electron_rate_per_s * exposure_s * dn_per_e)
        # shot noise (of signal and dark charge) and read noise: one Gaussian
        # of variance mean + read^2 [e-^2] (the mean is >= 0)
        noise = self._buffer(("noise", b), optical.shape)
        cv2.setRNGSeed(seed)  # OpenCV's generator of this thread
        cv2.randn(noise, 0.0, 1.0)
        sigma = cv2.addWeighted(signal, dn_per_e, signal, 0.0, (dark_e + cfg.read_noise_e**2) * dn_per_e**2,
                                dst=self._buffer(("sigma", b), optical.shape))
        cv2.accumulateProduct(cv2.sqrt(sigma, dst=sigma), noise, signal)  # signal + noise
        # ADC: round(black + (signal + dark + noise + DSNU) / (e- per DN)), clipped
        # to 0..max (the full well maps to the ADC's maximum: the full-well clip)
        cv2.addWeighted(signal, 1.0, self._adc_offset[raw][r0:r1], 1.0, dark_e * dn_per_e, dst=dn,
                        dtype=cv2.CV_16U)  # rounded, >= 0
        if cfg.adc_max_dn < 65535:
            cv2.min(dn, cfg.adc_max_dn, dst=dn)
        np.take(self._tone_lut[1], dn, out=toned, mode="clip")
        return cv2.sumElems(dn)[0]

    def _tone_table(self, gain: float) -> None:
        """ISP table DN -> 8 bit: black level, gain, tone curve (cached per gain)."""
        cfg = self.config
        if self._tone_lut is None or self._tone_lut[0] != gain:
            black = cfg.black_level_dn
            signal = gain * (np.arange(cfg.adc_max_dn + 1, dtype=float) - black) / (cfg.adc_max_dn - black)
            self._tone_lut = (gain, np.round(_tone(signal, cfg.tone_curve) * 255.0).astype(np.uint8))

    def _isp(self, toned: list[np.ndarray]) -> np.ndarray:
        """8-bit raw planes -> RGB image: demosaicing (Bayer), grey (mono) or
        the three planes, then the JPEG round trip; with worker threads in
        two horizontal strips (see :meth:`_compress`), each demosaiced from
        4 more rows on each side (the same values as demosaicing the whole)."""
        cfg = self.config
        H, W = self.height_px, self.width_px
        if cfg.compression == "none":
            if self._bayer:
                return cv2.cvtColor(toned[0], cv2.COLOR_BayerRGGB2RGB_EA)
            return cv2.cvtColor(toned[0], cv2.COLOR_GRAY2RGB) if self._mono else cv2.merge(toned)

        def strip(rows: tuple[int, int]) -> np.ndarray:
            r0, r1 = rows
            if self._bayer:
                a, b = max(0, r0 - 4), min(H, r1 + 4)
                bgr = cv2.cvtColor(toned[0][a:b], cv2.COLOR_BayerRGGB2BGR_EA,
                                   dst=self._buffer(("bgr", r0), (b - a, W, 3), np.uint8))
                image = bgr[r0 - a:r1 - a]
            elif self._mono:
                image = toned[0][r0:r1]
            else:
                image = cv2.merge([t[r0:r1] for t in toned[::-1]],
                                  dst=self._buffer(("bgr", r0), (r1 - r0, W, 3), np.uint8))
            return _jpeg_round_trip(image, codec=cfg.compression, quality=cfg.compression_quality)

        out = self._map(strip, self._strips())
        return out[0] if len(out) == 1 else np.concatenate(out, axis=0)

    def _strips(self) -> tuple:
        """Rows of the JPEG strips: two cut at an MCU boundary; the whole
        image without worker threads where that codes the same (4:2:2 chroma,
        grey), or below 32 rows."""
        cut = (self.height_px // 2) // 16 * 16
        if cut == 0 or self._threads == 1 and (self._mono or self.config.compression == "jpeg"):
            return ((0, self.height_px),)
        return ((0, cut), (cut, self.height_px))

    def _compress(self, image: np.ndarray) -> np.ndarray:
        """JPEG round trip of an RGB image, in the strips of :meth:`_strips`
        (coded in parallel): the DCT blocks are those of the whole image,
        and with 4:2:2 chroma or grey the image is the same bit for bit as
        coded whole; with 4:2:0 chroma the decoder's vertical chroma
        interpolation differs in the two rows at the cut (so 4:2:0 is always
        coded in the two strips)."""
        cfg = self.config
        bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        out = self._map(lambda rows: _jpeg_round_trip(bgr[rows[0]:rows[1]], codec=cfg.compression,
                                                      quality=cfg.compression_quality), self._strips())
        return out[0] if len(out) == 1 else np.concatenate(out, axis=0)


def _n_samples(streak_px: float, cap: int) -> int:
    """Remap samples along a streak: one (no streak) below 0.5 px, else
    ceil(L) + 1 (< 1 px apart), capped."""
    if streak_px < _NEGLIGIBLE_STREAK_PX:
        return 1
    return int(min(cap, max(2, math.ceil(streak_px) + 1)))


def _to_index16(p: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> uint16 index in 1/65535 steps (rounded, clipped)."""
    return cv2.max(cv2.min(cv2.addWeighted(p, 65535.0, p, 0.0, 0.5), 65535.49), 0.0).astype(np.uint16)


def _lighting_field(cfg: ImagingConfig, width_px: int, height_px: int, rng: np.random.Generator) -> np.ndarray:
    """(H, W) float32 irradiance factor: cloud shadows (a smooth random field
    thresholded at the ``cloud_shadow_cover`` quantile, soft edges; shadow
    keeps ``diffuse_fraction``) times ``1 + gradient x ramp`` (ramp from -1/2
    to 1/2 across the width, random direction)."""
    angle = rng.uniform(0.0, 2.0 * np.pi)
    cell = cfg.cloud_scale_px
    nx, ny = math.ceil(width_px / cell) + 4, math.ceil(height_px / cell) + 4
    coarse = rng.standard_normal((ny, nx))
    field = np.ones((height_px, width_px), np.float32)
    if cfg.cloud_shadow_cover > 0.0:
        coarse = cv2.GaussianBlur(coarse, (0, 0), 0.7)
        big = cv2.resize(coarse, (round(nx * cell), round(ny * cell)), interpolation=cv2.INTER_CUBIC)
        oy, ox = round(2 * cell), round(2 * cell)
        g = big[oy:oy + height_px, ox:ox + width_px]
        g = (g - g.mean()) / g.std()
        threshold = np.quantile(g, 1.0 - cfg.cloud_shadow_cover)
        shadow = 1.0 / (1.0 + np.exp(-(g - threshold) / 0.1))  # penumbra: 0.1 std wide (chosen)
        field = (1.0 - (1.0 - cfg.diffuse_fraction) * shadow).astype(np.float32)
    if cfg.illumination_gradient > 0.0:
        u = (np.arange(width_px) - (width_px - 1) / 2.0) / width_px
        v = (np.arange(height_px) - (height_px - 1) / 2.0) / width_px
        ramp = np.add.outer(v * np.sin(angle), u * np.cos(angle))
        field = (field * (1.0 + cfg.illumination_gradient * ramp)).astype(np.float32)
    return np.ascontiguousarray(field)


def _jpeg_round_trip(image: np.ndarray, *, codec: str, quality: int) -> np.ndarray:
    """JPEG encode and decode of a BGR image (what ``cv2.imencode`` takes)
    or of a grey one (2-D, coded as one channel) -> RGB."""
    if image.ndim == 2:
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE), cv2.COLOR_GRAY2RGB)
    sampling = cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422 if codec == "jpeg" else cv2.IMWRITE_JPEG_SAMPLING_FACTOR_420
    params = [cv2.IMWRITE_JPEG_QUALITY, quality, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, sampling]
    ok, buf = cv2.imencode(".jpg", image, params)
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR_RGB)
