"""Video: gymnasium's RecordVideo records the env's rgb_array frames to an mp4 (the ``video``
extra, moviepy, which ``make`` installs). Not skipped when moviepy is missing: it fails and
says how to install it."""

import gymnasium as gym
import numpy as np
import pytest

import disinfect_env  # noqa: F401  (registers the ids)


def test_record_video_writes_every_frame_of_an_episode(tmp_path):
    try:
        import imageio_ffmpeg
        import moviepy  # noqa: F401
    except ImportError as e:  # a failure, not a skip: `make` installs the extra
        pytest.fail(f"the video extra is missing ({e}); pip install -e '.[video]'")
    from gymnasium.wrappers import RecordVideo

    steps = 7
    env = gym.make("DisinfectNav-v0", map_name="paper20", render_mode="rgb_array",
                   max_episode_steps=steps)
    folder = tmp_path / "videos"
    env = RecordVideo(env, video_folder=str(folder), name_prefix="nav",
                      episode_trigger=lambda ep: ep == 0)
    env.reset(seed=0)
    first = env.unwrapped.render()
    done = False
    while not done:
        _, _, te, tr, _ = env.step(np.array([1.0, 0.0], dtype=np.float32))
        done = te or tr
    env.close()  # writes the file
    files = sorted(folder.glob("*.mp4"))
    assert [f.name for f in files] == ["nav-episode-0.mp4"]
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(files[0]))
    assert n_frames == steps + 1  # the reset frame and one per step
    reader = imageio_ffmpeg.read_frames(str(files[0]))
    meta = next(reader)
    # the encoder may pad the frame to a multiple of 16 pixels (macro blocks)
    assert meta["source_size"][0] >= first.shape[1] and meta["source_size"][1] >= first.shape[0]
    reader.close()
