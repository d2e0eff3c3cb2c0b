"""What decides a training's result (TrainConfig) and what it reports (epochs, result).

With the same config and the same gait set, training gives the same weights, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bmpuppet.errors import InputError
from bmpuppet.network.evaluation import FOUNDATION_RANK
from bmpuppet.network.model import Model


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides the result; with the same config and data, the same model."""

    hidden: int = 300                       # the paper's generator (--hidden)
    filter_hidden: int = 150                # the paper's Transition Filter (--filter-hidden)
    goal: float = 0.0008                    # --goal: under the fit check's 0.001, so a checkpoint can pass it
    seed: int = 0                           # --seed: every random draw of a training comes from it
    threads: int = 1                        # --threads: one a seed, so seeds side by side do not share a core
    first_goal: float = 0.02                # the paper's first adaptive goal; it halves as every gait meets it
    grace: int = 24                         # frames a run may take to reach its cycle unscored: evaluate's GRACE
    scored_frames: int = 60                 # two cycles of the slowest shipped gait (30 frames)
    learning_rate: float = 1e-3             # Adam's usual rate, up to the attractor goal
    attractor_learning_rate: float = 1e-3   # from the attractor goal on; = learning_rate, kept so models repeat
    final_learning_rate: float = 5e-5       # at the final goal: small steps that keep a met fit
    average_decay: float = 0.98             # checkpoints are the weights' moving average (~50 epochs): see generator
    attractor_goal: float = 0.01            # runs start from other states from here: before, there are no cycles
    phase_samples: int = 12                 # phases of each other gait switched from per epoch (evaluate: all)
    noise_starts: int = 2                   # noisy own states per gait and epoch: the cycle must pull them in
    steady_runs: bool = True                # each gait's long run goes on across epochs: the cycle kept is trained
    own_cycle_weight: float = 1.0           # runs from other states against the long run's cycle: one attractor
    worst_weight: float = 0.0               # off: no test or measurement varies it; kept so recorded models repeat
    settle_weight: float = 12.0             # --settle-weight
    settle_margin: float = 0.001            # a late frame this near the long run's cycle has arrived (MSE)
    reweigh_switches: bool = True           # --reweigh
    start_noise: float = 0.3                # the noise of noise_starts, in hidden units (within tanh's [-1, 1])
    met_weight: float = 0.2                 # a part that meets the goal pays less, and still enough to stay met
    max_epochs: int = 4500                  # --max-epochs
    restart_epochs: int = 1000              # short of the first goal by then, draw afresh (one sat 4500 epochs)
    max_seconds: float | None = None        # --max-minutes, in seconds
    polish_epochs: int = 1500               # only without a blend stage: epochs after the final goal is met
    check_every: int = 50                   # epochs between full evaluations, which pick the checkpoint
    finish_goal: float = 0.00125            # from here the full evaluation picks the checkpoint; finishing costs
    check_frames: int = 10_000              # evaluate's own stability run: a checkpoint's verdict is evaluate's
    collapse_factor: float = 10.0           # a gait this much worse than the best has hit a fixed point: roll back
    move_margin: float = 1.25               # no marker faster than this times its gait's fastest (evaluate: 1.5)
    move_weight: float = 10.0               # the weight of moves past move_margin
    bone_margin: float = 0.03               # thighs and shanks within 3% of their length (evaluate: 5%)
    bone_weight: float = 15.0               # the weight of stretch past bone_margin
    smooth_ratio: float = 0.95              # the filter must bring a run's peak frame change under this x raw
    smooth_weight: float = 30.0             # the weight of the peak change past smooth_ratio
    smooth_frames: int = 12                 # frames after a switch that evaluate's every-phase filter check reads
    filter_noise: float = 0.2               # --filter-noise
    filter_clean_weight: float = 4.0        # the filter leaves the data's frames where they are: see filter.py
    filter_reach_weight: float = 0.0033     # ... and each gait's reach (evaluate's gaits_keep_reach)
    reach_weight: float = 0.01              # each gait's long run keeps its reach, raw and filtered: see generator
    filter_epochs: int = 6000               # the filter trains first, on every frame of every gait
    filter_bone_weight: float = 10.0        # --filter-bone-weight
    context_gain: float = 1.1               # context weights' scale at the start: just past the edge of oscillation
    blend_runs: int = 4                     # --blend-runs; 0 trains no blends and fails the blend checks
    blend_epochs: int = 2500                # the longest blend stage (the shipped model passed 1,600 into it)
    blend_hold_epochs: int = 20             # a blend keeps its weight 1,680 frames: the evaluation's warm-up
    blend_bone_weight: float = 15.0         # a blend's legs past bone_margin of the two gaits' mean
    blend_move_weight: float = 10.0         # a blend's markers past move_margin of the faster gait
    blend_repeat_weight: float = 2.0        # a blend that repeats with no period between its two gaits'
    blend_recurrence_weight: float = 10.0   # a blend that does not come back to the curve it traced
    switch_smooth_weight: float = 30.0      # the weight of the every-phase filter cost
    switch_smooth_ratio: float = 0.9        # filtered peak change after a switch under this x raw (evaluate: 1.1)

    def check(self) -> None:
        """Raise InputError for sizes or rates that cannot train."""
        if self.hidden < 2 or self.filter_hidden < 2:
            raise InputError("hidden sizes must be at least 2")
        if not 0 < self.goal < self.first_goal:
            raise InputError(f"goal must be > 0 and below the first goal {self.first_goal}, got {self.goal}")
        if self.grace < 0 or self.scored_frames < 1:
            raise InputError("grace must be >= 0 and scored frames >= 1")
        if self.threads < 1:
            raise InputError("threads must be at least 1")
        if self.blend_runs < 0 or self.blend_epochs < 0 or min(
                self.blend_bone_weight, self.blend_move_weight, self.blend_repeat_weight,
                self.blend_recurrence_weight, self.switch_smooth_weight) < 0:
            raise InputError("blend runs, blend epochs, the blend stage's weights and the switch smoothing weight "
                             "must be >= 0")
        if self.blend_hold_epochs < 1:
            raise InputError("blend hold epochs must be at least 1 (1: a fresh blend weight every epoch)")
        if self.filter_noise < 0 or self.filter_bone_weight < 0:
            raise InputError("filter noise and filter bone weight must be >= 0")
        if self.restart_epochs < 0:
            raise InputError("restart epochs must be >= 0 (0: never draw the generator afresh)")
        if not 0.0 <= self.average_decay < 1.0:
            raise InputError(f"average decay must be in [0, 1) (0: the last weights), got {self.average_decay}")
        if self.smooth_frames < 1:
            raise InputError("smooth frames must be at least 1")


@dataclass
class EpochReport:
    """What one epoch achieved: per-gait mean and worst MSE over its starts, and the goal."""

    epoch: int
    goal: float
    mse: dict[str, float]
    worst: dict[str, float]
    loss: float
    check_score: float | None = None    # evaluation score when checked this epoch (< 1: all pass)


@dataclass
class TrainResult:
    """The best model seen, the loss history and whether training ended early."""

    model: Model
    history: list[EpochReport] = field(default_factory=list)
    reached_goal: bool = False
    targets_met: bool = False           # a checkpoint passed every check of the evaluation
    interrupted: bool = False           # Ctrl-C or a stop signal ended it
    timed_out: bool = False             # max_seconds ended it


def goal_score(config: TrainConfig) -> float:
    """The evaluation score below which a training has reached its goal and stops: every check
    with a blend stage; without one (blend_runs 0), every gait and switch check, the blend and
    every-phase filter checks being reported then, not trained for."""
    return 1.0 if config.blend_runs else FOUNDATION_RANK
