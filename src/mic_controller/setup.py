from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mic_controller"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="MIC suite maintainers",
    maintainer_email="mic-suite@example.org",
    description="Multiple Impedance Control core, controller node, MCAP recording and analysis.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "mic_node = mic_controller.mic_node:main",
            "mic_record = mic_controller.mic_record:main",
            "mic_analyze = mic_controller.mic_analyze:main",
        ],
    },
)
