"""Studies: the closed-loop engine, study set-up, and the applications built on them."""

from activemirror.studies.campaign.cases import run_campaign
from activemirror.studies.demo import run_demo
from activemirror.studies.design.control_limit import LimitSettings, run_control_limit
from activemirror.studies.design.gain_tuning import TuneSettings, run_tune_gains
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder, read_results
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop
from activemirror.studies.identify.workflow import IdentifyOptions, run_identify
from activemirror.studies.setup.config import StudyConfig, load_study, load_study_file
from activemirror.studies.setup.plants import plant_from_model
from activemirror.studies.setup.study import load_model, run_study, run_study_metrics
from activemirror.studies.sweep import load_sweep, run_sweep
from activemirror.studies.whatif.compare_plants import ComparisonSettings, compare_plants
from activemirror.studies.whatif.hinge_sweep import run_whatif

__all__ = [
    # the closed-loop engine
    "run_closed_loop", "ModalEngine", "plant_from_model", "CommandHistory", "Recorder", "read_results",
    # one study
    "StudyConfig", "load_study", "load_study_file", "load_model", "run_study", "run_study_metrics",
    # the applications
    "run_campaign", "load_sweep", "run_sweep", "run_demo", "compare_plants", "ComparisonSettings", "run_whatif",
    "run_control_limit", "LimitSettings", "run_tune_gains", "TuneSettings", "run_identify", "IdentifyOptions",
]
