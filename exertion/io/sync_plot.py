"""A picture of the sound around the beep: waveform, spectrogram, onset."""

from __future__ import annotations

import numpy as np
from exertion.io.figures import pyplot, save
from exertion.io.sync import envelope


def plot_beep(audio, result, path, span_s: float = 0.6) -> None:
    plt = pyplot()

    t0 = result.onset_s - span_s / 3
    a = max(0, int((t0 - audio.start_s) * audio.rate))
    b = min(len(audio.samples), a + int(span_s * audio.rate))
    x = audio.samples[a:b]
    t = audio.start_s + (a + np.arange(len(x))) / audio.rate
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 7), sharex=True,
                                        gridspec_kw={"height_ratios": [1, 1.4, 1]})
    ax1.plot(t, x, lw=0.5, color="#444")
    ax1.set_ylabel("sound")
    ax1.set_title(f"beep at {result.onset_s:.4f} s, {result.frequency_hz:.0f} Hz, "
                  f"{result.score_db:.1f} dB over the noise, confidence {result.confidence:.2f}")
    ax2.specgram(x, NFFT=512, Fs=audio.rate, noverlap=448, xextent=(t[0], t[-1]), cmap="magma")
    ax2.set_ylim(0, min(8000, audio.rate / 2))
    ax2.set_ylabel("Hz")
    env = envelope(x, audio.rate, result.frequency_hz)
    ax3.plot(t, env, color="#1f77b4")
    ax3.set_ylabel(f"{result.frequency_hz:.0f} Hz level")
    ax3.set_xlabel("video time (s)")
    for ax in (ax1, ax2, ax3):
        ax.axvline(result.onset_s, color="#d62728", lw=1.2)
    save(fig, path, dpi=110)
