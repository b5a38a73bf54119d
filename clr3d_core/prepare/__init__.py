"""A scene prepared for questions: segmented voxels, instances, rooms and a labelled mesh.

* :mod:`.structures`: :class:`LabelledMesh`, :class:`PreparedScene`;
* :mod:`.build`: :func:`prepare_scene` (field -> fused labels -> segmentation -> mesh);
* :mod:`.store`: the cache under ``SCENE/.clr3d/prepared/<features>/`` (:func:`load_prepared`);
* :mod:`.rooms`: room types inferred from the objects in a room;
* :mod:`.view`: :class:`PreparedView`, the executor's view with open-vocabulary matching;
* :mod:`.ask`: :func:`ask` -> :class:`Answer` (answer, program, highlight, trace, ms).
"""

from .ask import Answer, ask, ask_view
from .build import prepare_scene
from .store import load_prepared, prepared_dir, save_prepared
from .structures import LabelledMesh, PreparedScene
from .view import PreparedView

__all__ = ["Answer", "LabelledMesh", "PreparedScene", "PreparedView", "ask", "ask_view",
           "load_prepared", "prepare_scene", "prepared_dir", "save_prepared"]
