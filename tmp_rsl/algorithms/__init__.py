from tmp_rsl.algorithms.roa import ROA
from tmp_rsl.algorithms.storage import TMPStorage
from tmp_rsl.algorithms.tmp_student import TMPStudent
from tmp_rsl.algorithms.ts import TSStudent

__all__ = ["ROA", "TMPStorage", "TMPStudent", "TSStudent"]
