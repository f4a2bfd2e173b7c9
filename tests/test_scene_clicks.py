"""A click on the canvas is a click on the floor exactly where the pointer's ray meets nobody's body."""

import numpy as np

from app.page.scene import BODY_HEIGHT, BODY_RADIUS, ray_meets_body

PEOPLE = np.array([[0.0, 0.0], [3.0, 0.0]])


def test_a_ray_straight_down_onto_a_person_meets_them():
    """From above, onto a person's head: a hit; half a metre beside them: none."""
    assert ray_meets_body((0.1, 0.0, 20.0), (0, 0, -1), PEOPLE)
    assert not ray_meets_body((0.0, BODY_RADIUS + 0.5, 20.0), (0, 0, -1), PEOPLE)


def test_a_slanted_ray_meets_the_side_of_a_body_before_the_floor():
    """In the 3D view a ray aimed at a body's side lands on the floor behind it: still that person."""
    origin = np.array([-6.0, 0.0, BODY_HEIGHT / 2 + 0.6])
    target = np.array([0.0, 0.0, BODY_HEIGHT / 2])
    assert ray_meets_body(origin, target - origin, PEOPLE)
    over = np.array([0.0, 0.0, BODY_HEIGHT + 0.4])  # rises over the head: nobody
    assert not ray_meets_body(origin, over - origin, PEOPLE[:1])


def test_bigger_markers_are_hit_further_out_and_nobody_means_no_hit():
    """The page's marker size scales the bodies; with no people drawn every click is on the floor."""
    beside = (BODY_RADIUS + 0.2, 0.0, 20.0)
    assert not ray_meets_body(beside, (0, 0, -1), PEOPLE)
    assert ray_meets_body(beside, (0, 0, -1), PEOPLE, size=2.0)
    assert not ray_meets_body((0, 0, 20.0), (0, 0, -1), np.zeros((0, 2)))


def test_a_click_on_a_person_in_a_view_beside_the_main_one_is_no_floor_click():
    """With the Compare tab's views beside the main one, a click on one of their people (its own click
    selects that person) must not clear the selection; a click that meets nobody in any view does."""
    from types import SimpleNamespace

    import viser

    from app.page.scene import SceneView

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        floor_clicks = []
        side = SceneView(server, lambda *_: None, prefix="/side", offset=(10.0, 0.0))
        main = SceneView(server, lambda *_: None, on_floor_click=lambda: floor_clicks.append(1), peers=lambda: [side])
        main.drawn = side.drawn = (PEOPLE, 1.0)
        down = (0.0, 0.0, -1.0)
        main._clicked(SimpleNamespace(ray_origin=(10.0, 0.0, 20.0), ray_direction=down))  # a person beside
        main._clicked(SimpleNamespace(ray_origin=(0.0, 0.0, 20.0), ray_direction=down))  # a person of the main view
        assert floor_clicks == []
        main._clicked(SimpleNamespace(ray_origin=(5.0, 5.0, 20.0), ray_direction=down))  # nobody in either view
        side.visible = False  # the Compare tab closed: its people are gone from the canvas
        main._clicked(SimpleNamespace(ray_origin=(10.0, 0.0, 20.0), ray_direction=down))
        assert floor_clicks == [1, 1]
    finally:
        server.stop()
