"""Synthetic terrain for tests and benchmarks: fractal DEMs made on the spot, never committed.

:func:`fractal_heights` is spectral synthesis: white Gaussian noise filtered in the Fourier
domain to a power-law spectrum, P(k) ~ k^-beta (2-D wavenumber k), damped above a longest
wavelength. With beta = 3.5 and a relief of 100 m the slopes at 30 m cells have an RMS of
about 0.21, like the smoothed Jacksboro DEM's (0.18 along a 28 km diagonal of it); beta = 3
would give 0.54 (slope variance grows with the finest resolved wavenumber). One seed gives
one terrain.

:func:`write_fractal_geotiff` writes it as a GeoTIFF in a UTM CRS (rasterio), atomically, for
scenarios of 100 km routes; :func:`long_route_scenario` builds such a scenario.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tfopt.io import atomic_path

CELL_M = 30.0
SPECTRAL_EXPONENT = 3.5  # P(k) ~ k^-beta
LONGEST_WAVELENGTH_M = 20_000.0  # wavelengths above this are damped (no continent-scale tilt)
RELIEF_M = 100.0  # standard deviation of the heights
BASE_M = 400.0
UTM_CRS = "EPSG:32616"  # WGS 84 / UTM zone 16N (eastern Tennessee, like the Jacksboro DEM)
ORIGIN_M = (3_990_000.0, 700_000.0)  # (northing, easting) of the DEM's south-west corner


def fractal_heights(rows: int, cols: int, cell_m: float = CELL_M, seed: int = 0,
                    beta: float = SPECTRAL_EXPONENT, relief_m: float = RELIEF_M,
                    base_m: float = BASE_M,
                    longest_m: float = LONGEST_WAVELENGTH_M) -> np.ndarray:
    """Heights (m) on a rows x cols grid of ``cell_m`` cells with a k^-beta power spectrum.

    Amplitudes are |k|^(-beta / 2) (times a roll-off exp(-(k0 / k)^2) below the wavenumber
    k0 = 1 / ``longest_m``), phases those of white noise from ``seed``; the field is
    rescaled to standard deviation ``relief_m`` about ``base_m``. float32.
    """
    rng = np.random.default_rng(seed)
    noise = np.fft.rfft2(rng.standard_normal((rows, cols)))
    ky = np.fft.fftfreq(rows, d=cell_m)[:, None]
    kx = np.fft.rfftfreq(cols, d=cell_m)[None, :]
    k = np.hypot(kx, ky)
    k[0, 0] = np.inf  # no mean
    k0 = 1.0 / longest_m
    amplitude = k ** (-beta / 2.0) * np.exp(-(k0 / k) ** 2)
    z = np.fft.irfft2(noise * amplitude, s=(rows, cols))
    z *= relief_m / z.std()
    return (base_m + z).astype(np.float32)


def write_fractal_geotiff(path: str | Path, north_km: float, east_km: float,
                          cell_m: float = CELL_M, seed: int = 0,
                          origin_m: tuple[float, float] = ORIGIN_M, crs: str = UTM_CRS,
                          **spectrum) -> Path:
    """Write a fractal DEM covering ``north_km`` x ``east_km`` as a float32 GeoTIFF in ``crs``
    (a projected CRS in metres) with its south-west corner at ``origin_m`` (northing,
    easting); ``spectrum``: the keywords of :func:`fractal_heights`. Returns the path."""
    import rasterio
    from affine import Affine

    rows = int(math.ceil(north_km * 1000.0 / cell_m))
    cols = int(math.ceil(east_km * 1000.0 / cell_m))
    z = fractal_heights(rows, cols, cell_m, seed, **spectrum)
    path = Path(path)
    north0, east0 = origin_m
    transform = Affine(cell_m, 0.0, east0, 0.0, -cell_m, north0 + rows * cell_m)
    with atomic_path(path) as tmp:
        with rasterio.open(tmp, "w", driver="GTiff", height=rows, width=cols, count=1,
                           dtype="float32", crs=crs, transform=transform) as dst:
            dst.write(z[::-1], 1)  # row 0 of a north-up raster is the northern row
    return path


def long_route_scenario(dem_path: str | Path, length_km: float, eom: str = "tangent",
                        margin_m: float = 3000.0, speed: float = 60.0, K: float = 0.005,
                        smoothing: float = 1.0, origin_m: tuple[float, float] = ORIGIN_M,
                        threats: list[dict] | None = None):
    """A scenario flying ``length_km`` north along the middle of a DEM written by
    :func:`write_fractal_geotiff` (at ``origin_m``, at least ``length_km`` + 2 margins
    long), starting one margin in from its southern edge; ``smoothing`` (cells) as in the
    Jacksboro example; ``threats``: the scenario's threat tables, with ``along_km`` (from the
    start, on the route) in place of the position."""
    import rasterio

    from tfopt.scenario import scenario_from_dict

    with rasterio.open(dem_path) as src:
        east_mid = 0.5 * (src.bounds.left + src.bounds.right)
    north0 = origin_m[0] + margin_m
    placed = [{"x": north0 + 1000.0 * th["along_km"], "y": east_mid,
               **{k: v for k, v in th.items() if k != "along_km"}} for th in threats or []]
    return scenario_from_dict({
        "name": f"synthetic fractal DEM, {length_km:g} km", "units": "m",
        "vehicle": {"speed": speed, "eom": eom}, "cost": {"K": K},
        "start": {"x": north0, "y": east_mid},
        "target": {"x": north0 + 1000.0 * length_km, "y": east_mid},
        "terrain": {"dem": str(dem_path), "margin": margin_m, "smoothing": smoothing},
        "threats": placed})
