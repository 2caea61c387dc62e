"""Figures of run-up datasets (`jaxgear.runup`): the order map with the natural frequencies
drawn where `order x speed = f_n`, the spectrogram against speed with the mesh orders, and
the tracked amplitude of the mesh harmonics against speed. A leaf of the package."""

import numpy as np


_SCALES = {"m": (1e6, "um"), "N": (1.0, "N")}


def _scaled(ds, name):
    unit = ds[name].attrs.get("units", "")
    factor, label = _SCALES.get(unit, (1.0, unit))
    return np.asarray(ds[name].values) * factor, label


def stored_outputs(ds) -> list[str]:
    """The outputs a run-up dataset holds (`dte`, `mesh_force`, `bearing_force`,
    `acceleration`), in the order they were asked for."""
    names = ds.attrs.get("outputs")
    if names:
        return [n for n in str(names).split(",") if f"{n}_order_map" in ds]
    return [str(v)[: -len("_order_map")] for v in ds.data_vars if str(v).endswith("_order_map")]


def channel_labels(ds, output: str) -> list[str]:
    """The channels of `output`: the meshes (`"1"`, ...) of a mesh output, else the labels
    of its channel dimension (`"1:y"`, ... for the bearing forces)."""
    dim = ds[f"{output}_order_map"].dims[0]
    return [str(v) for v in np.asarray(ds[dim].values)]


def plot_runup(
    ds,
    *,
    output: str = "dte",
    mesh: int = 1,
    channel: str | None = None,
    max_order: float | None = None,
):
    """The run-up figure of `output` (one that the dataset holds: `"dte"`,
    `"mesh_force"`, `"bearing_force"`, `"acceleration"`): the order map (colour:
    amplitude in dB re its largest; y: orders of mesh `mesh`) with the modes' lines
    `order = 60 f_n / (z speed)`, the spectrogram with the mesh-order lines
    `f = k z speed / 60`, and the tracked harmonics against speed.

    **Arguments:** `mesh` (from 1): the mesh whose orders the y axis counts, and for a
    mesh output (`dte`, `mesh_force`) the channel shown. `channel`: for the other outputs,
    the channel's label (`"1:y"`: body 1 along the line of action; default the first);
    their tracked panel shows every mesh's harmonics. `max_order`: the top of the order
    axis (default the dataset's).

    **Returns:** a matplotlib `Figure`.

    **Raises:** `ValueError` for an output, a mesh or a channel the dataset does not have.
    """
    import matplotlib.pyplot as plt

    outputs = stored_outputs(ds)
    if output not in outputs:
        raise ValueError(f"the dataset has no output {output!r}; it has {', '.join(outputs)}")
    meshes = np.asarray(ds["mesh"].values)
    if mesh not in meshes:
        raise ValueError(f"mesh {mesh} is not one of {meshes.tolist()}")
    k = int(np.flatnonzero(meshes == mesh)[0])
    z_all = np.asarray(ds["mesh_order"].values, dtype=float)
    z = float(z_all[k])
    per_mesh = ds[f"{output}_order_map"].dims[0] == "mesh"
    labels = channel_labels(ds, output)
    if per_mesh:
        if channel is not None:
            raise ValueError(f"{output} is per mesh: choose it with mesh=, not channel=")
        c, where = k, f"mesh {mesh}"
    else:
        if channel is None:
            channel = labels[0]
        if channel not in labels:
            raise ValueError(f"{output} has no channel {channel!r}; it has {', '.join(labels)}")
        c, where = labels.index(channel), f"{ds[f'{output}_order_map'].dims[0]} {channel}"
    max_order = float(ds.attrs.get("max_order", 4.0) if max_order is None else max_order)
    f_n = np.asarray(ds["natural_frequency"].values)
    amp, unit = _scaled(ds, f"{output}_order_map")
    amp = amp[c]
    window_speed = np.asarray(ds["window_speed"].values)
    orders = np.asarray(ds["order"].values) / z
    keep = orders <= max_order
    fig, axes = plt.subplots(3, 1, figsize=(9, 11), layout="constrained")
    ax = axes[0]
    db = 20 * np.log10(np.maximum(amp[:, keep].T, 1e-300) / max(amp[:, keep].max(), 1e-300))
    mesh_ = ax.pcolormesh(window_speed, orders[keep], db, vmin=-80, vmax=0, shading="nearest")
    fig.colorbar(mesh_, ax=ax, label="dB re largest")
    speed = np.linspace(window_speed.min(), window_speed.max(), 400)
    for f in f_n:
        line = 60 * f / (z * speed)
        ax.plot(speed, line, color="w", lw=0.7, ls="--")
        inside = (line > 0) & (line < max_order)
        if np.any(inside):
            i = int(np.flatnonzero(inside)[0])
            ax.text(speed[i], min(line[i], 0.97 * max_order), f"{f:.0f} Hz", color="w", fontsize=7)
    ax.set(
        xlabel="input speed (rpm)",
        ylabel=f"order of mesh {mesh}",
        ylim=(0, max_order),
        title=f"{output} order map, {where} "
        f"({ds.attrs.get('window_revolutions')}-revolution Hann windows, "
        f"{100 * float(ds.attrs.get('overlap', 0)):.0f} % overlap); lines: order x speed = f_n",
    )
    ax = axes[1]
    spec, _ = _scaled(ds, f"{output}_spectrogram")
    freqs = np.asarray(ds["frequency"].values)
    frame_speed = np.asarray(ds["frame_speed"].values)
    top = max_order * z * window_speed.max() / 60
    fkeep = freqs <= top
    s = spec[c][:, fkeep].T
    db = 20 * np.log10(np.maximum(s, 1e-300) / max(s.max(), 1e-300))
    mesh_ = ax.pcolormesh(frame_speed, freqs[fkeep], db, vmin=-80, vmax=0, shading="nearest")
    fig.colorbar(mesh_, ax=ax, label="dB re largest")
    for h in range(1, int(max_order) + 1):
        ax.plot(speed, h * z * speed / 60, color="w", lw=0.6, ls=":")
    for f in f_n[f_n <= top]:
        ax.axhline(f, color="w", lw=0.6, ls="--")
    ax.set(
        xlabel="input speed (rpm)",
        ylabel="frequency (Hz)",
        ylim=(0, top),
        title=f"spectrogram, {where} (dashed: natural frequencies; dotted: mesh {mesh} orders)",
    )
    ax = axes[2]
    tracked, unit = _scaled(ds, f"{output}_tracked")
    harmonics = np.asarray(ds["harmonic"].values)
    # (mesh, window, harmonic) of each mesh's own harmonics, or (channel, window, mesh,
    # harmonic) of every mesh's
    lines = (
        [(k, tracked[c, :, j]) for j in range(harmonics.size)]
        if per_mesh
        else [(m, tracked[c, :, m, j]) for m in range(z_all.size) for j in range(harmonics.size)]
    )
    for i, (m, values) in enumerate(lines):
        h = harmonics[i % harmonics.size]
        name = f"mesh order {h}" if per_mesh or z_all.size == 1 else f"mesh {m + 1} order {h}"
        ax.semilogy(window_speed, values, lw=1.0, color=f"C{i}", label=name)
        for f in f_n:
            at = 60 * f / (h * z_all[m])
            if window_speed.min() <= at <= window_speed.max():
                ax.axvline(at, color=f"C{i}", lw=0.5, ls="--")
    ax.set(
        xlabel="input speed (rpm)",
        ylabel=f"{output} amplitude ({unit})",
        title=f"tracked orders, {where} (dashed: where each order meets a natural frequency)",
    )
    ax.legend(fontsize=8)
    return fig
